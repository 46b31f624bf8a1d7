# @package _global_
# The paper's sequence-length study (supplementary, "The Influence of Sequence Length"):
# 5, 7, 9 and 11-frame windows, as one multirun. Runs on the synthetic default as on
# KITTI/TUM. A sweep on the command line replaces this one (-m data.seq_len=3,4).
# python -m vo.train -m +experiment=seq_len_sweep
# then: python tools/collect_results.py <the multirun folder>  (error against length plot)
hydra:
  sweeper:
    params:
      # Frames per window of the multirun's jobs (the memory's N follows: slots = seq_len).
      data.seq_len: 5,7,9,11
# Names the runs in dashboards (wandb tag) and result folders.
experiment: seq_len_sweep
