# @package _global_
# The full model (paper "Ours"): tracking, parallax memory, refining with spatial-temporal
# attention. The variant group names the four model variants of the paper's ablation study
# (Table 3) so one multirun can sweep them: `variant=full,tracking,temp,spat`.
defaults:
  - override /model/memory: parallax
  - override /model/attention: spatial_temporal
# Short name of the model variant, used in result tables and dashboard tags.
variant: full
