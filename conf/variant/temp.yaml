# @package _global_
# Without temporal attention (paper "Ours (w/o temp atten)"): memories averaged over the valid
# slots, no temporal nor spatial attention. The paper removes "the temporal attention and
# spatial attention progressively" (Section 4.4, Ablation Study): w/o spat atten keeps the
# temporal attention (variant=spat), w/o temp atten then drops both, as Table 3's caption
# ("averaging the all memories as input") describes.
defaults:
  - override /model/memory: parallax
  - override /model/attention: average
variant: temp
