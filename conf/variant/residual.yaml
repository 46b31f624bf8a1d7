# @package _global_
# Not the paper's (issue 26): the full model whose refiner corrects the tracker's accumulated
# pose instead of regressing the absolute pose anew (model.refiner.output=residual), so that it
# starts from tracking's estimate and learns only what the memory and the observation add.
# Compare it with `full` and `tracking` under the probes (vo.models.probes).
defaults:
  - override /model/memory: parallax
  - override /model/attention: spatial_temporal
model:
  refiner:
    output: residual
variant: residual
