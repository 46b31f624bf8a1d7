# @package _global_
# The ablation benchmark (issue: an ablation that can resolve an ordering): the paper's four
# variants plus the full model with causal memory scope and a DeepVO-style baseline, on the
# synthetic street set and the room set (conf/bench/), three seeds each: 6 x 2 x 3 = 36 runs.
# Images are 64x192, every third frame, runs 1000 steps from an encoder pretrained on
# rendered optical flow (the paper pretrains on FlyingChairs), which is required:
#   python -m vo.pretrain_flow flow_set.height=64 flow_set.width=192 flow_set.scenes=10 \
#       steps=3000 step_size=1200 batch_size=16 out=<flownets.pth>
#   python -m vo.train -m +experiment=ablation_bench model.encoder.pretrained=<flownets.pth>
#   python tools/collect_results.py <the multirun folder> --mean-over seed
# These settings were chosen on generator seed 1's sets (data.seed=1: other scenes); the
# benchmark reports on seed 0's held-out sequences (README, "Ablation benchmark", which also
# has its measured time: 74 min 50 s for the 36 runs on 2 cores, plus the pretraining).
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
  # Every third frame: at 192 px wide a street frame turns the view by about 0.8 px. In one
  # probe each (seed 1, generator seed 1, 800 steps) the per-frame yaw correlation with the
  # ground truth was 0.27 from consecutive frames and 0.73-0.74 three frames apart. A pair then moves the image about half as much as a
  # KITTI pair at 1241 px (streets, 10 Hz), and about as much as a TUM pair at 640 px
  # (rooms, 30 Hz).
  stride: 3
model:
  encoder:
    # Required: a FlowNetS checkpoint of this width from vo.pretrain_flow (see above).
    pretrained: ???
optim:
  # Halve the learning rate (conf/train.yaml: 1e-3) once, at step 600.
  step_size: 600
  # No weight decay. With the paper's 4e-4 (Adam's L2) at lr 1e-3, all 18 room runs of the
  # first benchmark run ended with encoder weights of 1e-15 to 1e-8 (predicting a
  # constant), while the street runs kept theirs (README, "Ablation benchmark").
  weight_decay: 0.0
trainer:
  max_steps: 1000
  # One validation, at the end (its numbers are the run's results.json).
  val_check_interval: 1000
callbacks:
  checkpoint:
    every_n_train_steps: 500
hydra:
  sweeper:
    params:
      bench: street,rooms
      variant: full,causal,tracking,temp,spat,deepvo
      seed: 1,2,3
