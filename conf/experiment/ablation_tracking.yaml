# @package _global_
# Paper ablation (Table 3): Tracking only: memory none, no refining branch.
# python -m vo.train +experiment=ablation_tracking
defaults:
  - override /variant: tracking
experiment: ablation_tracking
