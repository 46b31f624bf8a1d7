# @package _global_
# Not the paper's (issue 26): the full model whose refiner corrects each of the tracker's steps
# (model.refiner.output=step_residual) and integrates the corrected steps, so that a failed
# step can be fixed without changing the others; `residual` corrects the accumulated pose.
# Compare it with `full` and `tracking` under the probes (vo.models.probes).
defaults:
  - override /model/memory: parallax
  - override /model/attention: spatial_temporal
model:
  refiner:
    output: step_residual
variant: step_residual
