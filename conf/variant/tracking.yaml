# @package _global_
# Tracking only (paper "Ours (tracking)"): no memory, so no refining branch is built and the
# absolute poses are the integrated relative poses.
defaults:
  - override /model/memory: none
variant: tracking
