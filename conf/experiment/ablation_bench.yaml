# @package _global_
# The ablation benchmark: the paper's four variants plus the full model with causal memory
# scope and a DeepVO-style baseline, seeds 1-3 (6 x 3 = 18 runs), on the synthetic street set
# (bench=street, the default) or the room set (bench=rooms; conf/bench/). Each set needs an
# encoder pretrained on rendered optical flow of its own kind of scene (conf/pretrain_flow.yaml):
#   python -m vo.pretrain_flow flow_set.height=64 flow_set.width=192 \
#       steps=3000 step_size=1200 batch_size=16 out=<streets.pth>
#   python -m vo.pretrain_flow flow_set.layouts=[tum] flow_set.height=64 flow_set.width=192 \
#       flow_set.scenes=10 flow_set.held_out=1 steps=3000 step_size=1200 batch_size=16 \
#       weight_decay=0 out=<rooms.pth>
#   python -m vo.train -m +experiment=ablation_bench bench=street model.encoder.pretrained=<streets.pth>
#   python -m vo.train -m +experiment=ablation_bench bench=rooms model.encoder.pretrained=<rooms.pth>
#   python tools/collect_results.py <the multirun folder> --mean-over seed
# Settings chosen on generator seed 1's sets (data.seed=1); results, wall times and machines:
# docs/RESULTS.md#ablation-benchmark-commands-and-wall-time. More seeds: add `seed=4,5,6`.
defaults:
  - /bench: street
experiment: ablation_bench
data:
  # Network input height in pixels: at 64x192 the FlowNetS features are 1x3 maps (stride 64),
  # which the deepvo variant's LSTM takes average-pooled to its [2, 6] grid (lstm.yaml).
  height: 64
  # Network input width in pixels.
  width: 192
  # Frames per window (paper: 11).
  seq_len: 5
  # Take every third frame (at 192 px a street frame turns the view by about 0.8 px).
  # why this default: docs/RESULTS.md#ablation-benchmark-settings
  stride: 3
model:
  encoder:
    # Required: a FlowNetS checkpoint of this width from vo.pretrain_flow (see above).
    pretrained: ???
    # BatchNorm keeps the flow pretraining's running statistics (true) or uses batch ones.
    # why this default: docs/RESULTS.md#ablation-benchmark-settings
    frozen_batch_norm: true
optim:
  # Optimiser steps before the learning rate (conf/train.yaml: 1e-3) is halved, once.
  step_size: 600
  # Encoder learning rate as a multiple of lr, in [0, 1] (paper: 1.0).
  # why this default: docs/RESULTS.md#ablation-benchmark-settings
  encoder_lr_scale: 0.1
  # L2 weight decay (paper: 4e-4; at lr 1e-3 it zeroed every room run's encoder).
  # why this default: docs/RESULTS.md#ablation-benchmark-rooms
  weight_decay: 0.0
trainer:
  # Optimiser steps per run.
  max_steps: 1000
  # One validation, at the end (its numbers are the run's results.json).
  val_check_interval: 1000
callbacks:
  checkpoint:
    # Optimiser steps between writes of last.ckpt.
    every_n_train_steps: 500
hydra:
  sweeper:
    params:
      # The six variants of the benchmark (conf/variant/).
      variant: full,causal,tracking,temp,spat,deepvo
      # Training seeds (a command-line `seed=...` sweep replaces these).
      seed: 1,2,3
