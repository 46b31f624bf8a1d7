# @package _global_
# The full model, named explicitly (it is also the default).
defaults:
  - override /variant: full
experiment: full
