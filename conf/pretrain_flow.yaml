# Encoder pretraining on optical flow: `python -m vo.pretrain_flow [overrides]`.
# The paper pretrains its FlowNetS encoder on FlyingChairs (Section 4.1). Nothing can be
# downloaded here, so this trains FlowNetS (encoder + FlowNet's decoder, vo.models.flow_decoder)
# on exact flow rendered from synthetic street and room scenes that no pose dataset contains
# (vo.data.flow), and writes a FlowNetPytorch-format checkpoint that a pose training loads with
# `model.encoder.pretrained=<out>` (same encoder width and batch_norm).
defaults:
  - paths: default
  - hydra: default
  - _self_

# Names the output folder (<paths.output_root>/<task_name>/runs/<time>).
task_name: pretrain_flow
# Seed of the weights' init and the pair order; same seed + config = same checkpoint.
seed: 0
# The checkpoint written at the end (never overwritten: an existing file stops the run
# before training). <run dir>/results.json holds the held-out endpoint errors.
out: ${paths.output_dir}/flownets.pth
# The encoder to pretrain: must match the pose training's model.encoder.
encoder:
  # Channel multiplier (0.125: the embedded default's; 1.0: FlowNetS).
  width: 0.125
  # BatchNorm after every encoder conv (the embedded default's true; the paper's false).
  batch_norm: true
# The rendered pairs (vo.data.flow.ensure_flow_set): generated on first use, then reused.
flow_set:
  # The set's folder, named by its layouts and sizes (the folder's manifest is checked: a
  # set with other parameters is refused, never overwritten).
  root: ${paths.cache_dir}/flow/v1_${vo.join:${.layouts}}_n${.scenes}_f${.frames}_s${.seed}_${.width}x${.height}
  # Scene kinds: kitti (streets, car motion) and/or tum (rooms, hand-held motion). One kind
  # per encoder: in one set the rooms are not learned and the streets less well. At 64x192
  # (10 scenes each, 3000 steps, one run each), held-out EPE against zero flow's, gap 1: streets
  # alone 1.14 px (4.25), rooms alone 7.44 px (12.76); both in one set: streets 1.68 px
  # (weight decay 0; 2.41 with 4e-4), rooms 12.62 px (zero flow: 12.76). Room pairs move
  # far more (mean 12.8 px a frame at 192 px wide, streets 4.3). Pretrain `[tum]` for a room
  # training (`bench=rooms`).
  layouts: [kitti]
  # Scenes per layout; the last `held_out` of each are only scored. Rendering is cheap (about
  # 0.25 s a scene at 64x192); the steps, not the scenes, set the time. 40 against 10 at 64x192
  # (streets): held-out EPE 1.15 against 1.20 px on the same 4 scenes; its street pose models
  # beat one 10-scene encoder's (ATE -5.1 m [-8.7, -1.5], three seeds) and did not differ from
  # another's (-1.4 [-5.1, 2.3]) (README, "Pretraining the encoder").
  scenes: 40
  # Frames per scene (10 Hz: streets 0.5-1.2 m a frame, rooms about 3 cm).
  frames: 40
  # Generator seed: not the pose datasets' (0), so no held-out pose scene is trained on.
  seed: 1000
  # Image height in pixels: the pose training's data.height.
  height: 128
  # Image width in pixels: the pose training's data.width.
  width: 384
  # Scenes per layout held out to score the flow. Several: one scene's flow can be ten times
  # another's (an abrupt room turn moves the view by 40% of its width), so one scene is not a
  # reliable score.
  held_out: 4
# Largest frame gap of a pair (1: consecutive frames; 2 also pairs every other frame).
max_gap: 2
# Pairs per step.
batch_size: 8
# Optimiser steps.
steps: 2000
# Adam's initial learning rate, halved every step_size steps.
lr: 1.0e-3
# Steps between halvings of the learning rate.
step_size: 800
# L2 weight decay (FlowNetPytorch's 4e-4). Unlike the pose training's (conf/train.yaml), it
# showed no harm here: streets alone, one run each, held-out EPE 2.46 px at 4e-4, 2.54 at 0.
weight_decay: 4.0e-4
# bf16-auto: bf16 autocast on a CPU with AMX-bf16 or on CUDA, else float32;
# bf16-mixed: bf16 autocast; 32-true: float32.
precision: bf16-auto
# auto (CUDA when available), cpu, cuda or cuda:N.
device: auto
# DataLoader worker processes (0 loads in the training process).
num_workers: 1
# Steps between progress lines in the log.
log_every: 100
# Frame normalisation, (x / 255 - mean) / std: the pose training's data.mean / data.std.
mean: [0.45, 0.432, 0.411]
std: [1.0, 1.0, 1.0]

hydra:
  output_subdir: null
