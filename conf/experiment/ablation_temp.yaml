# @package _global_
# Paper ablation (Table 3): No temporal (nor spatial) attention: memories averaged.
# python -m vo.train +experiment=ablation_temp
defaults:
  - override /variant: temp
experiment: ablation_temp
