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
  # Scene kinds: kitti (streets, car motion) and/or tum (rooms, hand-held motion); one kind
  # per encoder, `[tum]` for a room training (bench=rooms).
  # why this default: docs/RESULTS.md#flow-pretraining
  layouts: [kitti]
  # Scenes per layout (>= held_out + 1); the last `held_out` of each are only scored.
  # why this default: docs/RESULTS.md#flow-pretraining
  scenes: 40
  # Frames per scene (10 Hz: streets 0.5-1.2 m a frame, rooms about 3 cm).
  frames: 40
  # Generator seed: not the pose datasets' (0), so no held-out pose scene is trained on.
  seed: 1000
  # Image height in pixels: the pose training's data.height.
  height: 128
  # Image width in pixels: the pose training's data.width.
  width: 384
  # Scenes per layout held out to score the flow (>= 1); several, since one scene's flow can
  # be ten times another's.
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
# L2 weight decay (FlowNetPytorch's 4e-4; the room command passes 0).
# why this default: docs/RESULTS.md#flow-pretraining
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
