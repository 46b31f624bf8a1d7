# @package _global_
# The full model with causal memory scope: view t is refined only against the states stored
# up to t (online output, one pose per frame), instead of the paper's window scope where
# every view is refined against the whole window's memory. Compared with `full` in the
# ablation benchmark (+experiment=ablation_bench).
defaults:
  - override /model/memory: parallax
  - override /model/attention: spatial_temporal
model:
  memory:
    scope: causal
variant: causal
