# @package _global_
# The ablation benchmark (issue: an ablation that can resolve an ordering): the paper's four
# variants plus the full model with causal memory scope and a DeepVO-style baseline, on the
# synthetic street set and the room set (conf/bench/), three seeds each: 6 x 2 x 3 = 36 runs.
# Images are 64x192 and runs 800 steps, aimed at about 90 minutes on a 2-core CPU: an
# estimate (about 2.5 min a run from the default's step time), not a measured benchmark run;
# its one probe ran beside other jobs (README, "Ablation benchmark").
#   python -m vo.train -m +experiment=ablation_bench
#   python tools/collect_results.py <the multirun folder> --mean-over seed
# One set or other seeds: add `bench=street` or `seed=4,5,6` (a command-line sweep replaces
# the one below).
defaults:
  - /bench: street
experiment: ablation_bench
data:
  # 64x192 frames: the FlowNetS features are 1x3 maps (stride 64). The deepvo variant's
  # LSTM takes them average-pooled to its [2, 6] grid (each cell repeated 2x2: the same
  # function class as flattening the 1x3 map, conf/model/tracker/lstm.yaml).
  height: 64
  width: 192
  seq_len: 5
trainer:
  max_steps: 800
  # One validation, at the end (its numbers are the run's results.json).
  val_check_interval: 800
callbacks:
  checkpoint:
    every_n_train_steps: 400
hydra:
  sweeper:
    params:
      bench: street,rooms
      variant: full,causal,tracking,temp,spat,deepvo
      seed: 1,2,3
