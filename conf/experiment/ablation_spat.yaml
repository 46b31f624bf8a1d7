# @package _global_
# Paper ablation (Table 3): No spatial attention: temporal attention only.
# python -m vo.train +experiment=ablation_spat
defaults:
  - override /variant: spat
experiment: ablation_spat
