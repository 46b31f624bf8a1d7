# @package _global_
# Without temporal attention (paper "Ours (w/o temp atten)"): memories averaged over the valid
# slots, no temporal nor spatial attention.
defaults:
  - override /model/memory: parallax
  - override /model/attention: average
variant: temp
