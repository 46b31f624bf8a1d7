# @package _global_
# The paper's ablation study as one multirun: the four model variants of Table 3.
# python -m vo.train -m +experiment=ablation_suite
# then: python tools/collect_results.py <the multirun folder>
hydra:
  sweeper:
    params:
      variant: full,tracking,temp,spat
experiment: ablation_suite
