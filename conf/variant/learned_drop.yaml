# @package _global_
# Not the paper's (issue 26): the full model with the learned attention (query/key
# projections and a learned temperature, conf/model/attention/learned.yaml) and observation
# dropout in training (model.refiner.observation_dropout), so that the refiner learns to take a
# view's motion from the memory when its observation is missing. Compare it with `full`
# under the probes (vo.models.probes: no_observation, no_memory).
defaults:
  - override /model/memory: parallax
  - override /model/attention: learned
model:
  refiner:
    observation_dropout: 0.3
variant: learned_drop
