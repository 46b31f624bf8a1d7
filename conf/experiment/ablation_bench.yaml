# @package _global_
# The ablation benchmark (issue: an ablation that can resolve an ordering): the paper's four
# variants plus the full model with causal memory scope and a DeepVO-style baseline, on the
# synthetic street set (bench=street, the default) or the room set (bench=rooms; conf/bench/),
# three seeds each: 6 x 3 = 18 runs per set.
# Images are 64x192, every third frame, runs 1000 steps from an encoder pretrained on
# rendered optical flow of the set's own kind of scene (the paper pretrains on FlyingChairs;
# one encoder for both kinds learns neither flow well, conf/pretrain_flow.yaml), which is
# required; so each set is its own sweep:
#   python -m vo.pretrain_flow flow_set.height=64 flow_set.width=192 \
#       steps=3000 step_size=1200 batch_size=16 out=<streets.pth>
#   python -m vo.pretrain_flow flow_set.layouts=[tum] flow_set.height=64 flow_set.width=192 \
#       flow_set.scenes=10 flow_set.held_out=1 steps=3000 step_size=1200 batch_size=16 \
#       weight_decay=0 out=<rooms.pth>
#   python -m vo.train -m +experiment=ablation_bench bench=street model.encoder.pretrained=<streets.pth>
#   python -m vo.train -m +experiment=ablation_bench bench=rooms model.encoder.pretrained=<rooms.pth>
#   python tools/collect_results.py <the multirun folder> --mean-over seed
# These settings were chosen on generator seed 1's sets (data.seed=1: other scenes); the
# benchmark reports on seed 0's held-out sequences (README, "Ablation benchmark", which also
# has its measured times on a 2-core CPU in float32: 27.0 min for the street set's 18 runs
# plus 4.2 min for its pretraining, 26.2 min for the room set's plus 3.7 min for its
# pretraining; 61 min in all).
# Other seeds: add `seed=4,5,6` (a command-line sweep replaces the one below).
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
    # BatchNorm keeps the flow pretraining's statistics. With batch statistics a street
    # model predicted 0.94 of the true step length on its own training windows in training
    # mode but 0.78 in evaluation mode (running statistics): a batch of 4 windows of
    # consecutive frames is not the population. Generator seed 1's street set, full
    # variant, seeds 1-3: t_rel 13.7 / 13.7 / 11.0 % against 14.7 / 17.4 / 12.1 (lower on
    # every seed; paired -2.0 [-5.8, 1.9], not significant), ATE 6.8 / 6.3 / 7.9 m against
    # 8.4 / 8.0 / 7.1; at the encoder's full rate (scale 1.0) frozen statistics were worse
    # on every seed (t_rel 17.1 / 29.8 / 56.2; paired +21.6 [-31.6, 74.8]).
    frozen_batch_norm: true
optim:
  # Halve the learning rate (conf/train.yaml: 1e-3) once, at step 600.
  step_size: 600
  # The pretrained encoder learns at a tenth of the rate, so its flow features survive the
  # first steps. Generator seed 1's street set, full variant, seeds 1-3, streets-only flow
  # encoder: t_rel 14.7 / 17.4 / 12.1 % against 14.0 / 25.2 / 17.3 at the full rate, ATE
  # 8.4 / 8.0 / 7.1 m against 8.9 / 13.7 / 10.8 (paired -3.3 [-9.7, 3.1]), speed correlation
  # 0.70-0.78 against 0.47-0.64.
  encoder_lr_scale: 0.1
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
      variant: full,causal,tracking,temp,spat,deepvo
      seed: 1,2,3
