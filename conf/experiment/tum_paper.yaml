# @package _global_
# The paper's TUM RGB-D setting (Section 4.1 and the supplementary material): 11-frame
# windows, k = 1, memory thresholds 0.01 rad / 0.01 m (set by data=tum), the 19 training
# and 10 test sequences of the supplementary tables (data.train_sequences / test_sequences
# in conf/data/tum.yaml), full-width FlowNetS (pretrained: required, as in kitti_paper), the
# same optimiser schedule as KITTI, no gradient clipping.
# The default trainer (precision bf16-auto) trains in bf16 on a GPU or an AMX CPU; add
# trainer.precision=32-true for float32.
# python -m vo.train +experiment=tum_paper data.root=/data/tum \
#   model.encoder.pretrained=/data/flownets.pth.tar
defaults:
  - override /data: tum
  # The paper's FlowNetS: full width, no BatchNorm, `pretrained` required (a checkpoint, or
  # `scratch` for random init on purpose); without it the run stops naming the key.
  - override /model/encoder: flownets_paper
experiment: tum_paper
data:
  seq_len: 11
  batch_size: 4
model:
  encoder:
    # Full width again: conf/train.yaml's CPU default (0.125) is merged after the group.
    width: 1.0
optim:
  lr: 1.0e-4
  # The paper's L2 weight decay again: conf/train.yaml's CPU default (0) is merged after
  # the group.
  weight_decay: 4.0e-4
  step_size: 60000
  gamma: 0.5
trainer:
  max_steps: 150000
  val_check_interval: 5000
  # The paper clips no gradients (the default trainer clips the norm at 1.0).
  gradient_clip_val: null
callbacks:
  checkpoint:
    every_n_train_steps: 1000
