# @package _global_
# The paper's ablation study (Table 3) as one multirun: the four model variants, each
# trained and validated with everything else equal. Runs on the synthetic default as on
# KITTI/TUM (add data=kitti data.root=... to the command).
# python -m vo.train -m +experiment=ablation_suite
# then: python tools/collect_results.py <the multirun folder>  (a column per variant)
hydra:
  sweeper:
    params:
      # The multirun's jobs, in this order: full model, tracking only, w/o temporal
      # attention (memories averaged), w/o spatial attention (conf/variant/).
      variant: full,tracking,temp,spat
# Names the runs in dashboards (wandb tag) and result folders.
experiment: ablation_suite
