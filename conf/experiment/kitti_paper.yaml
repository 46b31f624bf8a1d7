# @package _global_
# The paper's KITTI setting (Section 4.1): 11-frame windows of 1280x384 left colour images,
# sequences 00, 02, 08, 09 for training and 03-07, 10 for testing, full-width FlowNetS
# (pretrained on FlyingChairs: model.encoder.pretrained=/path/to/flownets.pth.tar is required,
# or model.encoder.pretrained=scratch), no gradient clipping,
# Adam (0.9, 0.99), weight decay 4e-4, lr 1e-4 halved every 60k steps, batch 4, 150k steps.
# The default trainer (precision bf16-auto) trains in bf16 on a GPU or an AMX CPU; add
# trainer.precision=32-true for float32.
# python -m vo.train +experiment=kitti_paper data.root=/data/kitti/odometry/dataset \
#   model.encoder.pretrained=/data/flownets.pth.tar
defaults:
  - override /data: kitti
  # The paper's FlowNetS: full width, no BatchNorm, `pretrained` required (a checkpoint, or
  # `scratch` for random init on purpose); without it the run stops naming the key.
  - override /model/encoder: flownets_paper
experiment: kitti_paper
data:
  seq_len: 11
  height: 384
  width: 1280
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
