# @package _global_
# Without spatial attention (paper "Ours (w/o spat atten)"): temporal attention only.
defaults:
  - override /model/memory: parallax
  - override /model/attention: temporal
variant: spat
