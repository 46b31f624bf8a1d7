# @package _global_
# The ablation benchmark's room set (+experiment=ablation_bench bench=rooms): synthetic
# TUM-like hand-held motion in rooms (30 Hz), scored like the paper's Table 3 (translational
# RPE in m/s, val/rpe_trans) and ATE. 24 generated sequences of 200 frames: 16 train, the last
# 8 held out (53 s of camera motion).
data:
  layout: tum
  # Generated sequences; the last held_out ones are validated on. With 72 (64 training rooms)
  # the models stopped memorising their rooms' translation and predicted almost none
  # (README, "Ablation benchmark").
  sequences: 24
  # Frames per sequence (6.7 s at 30 Hz).
  frames: 200
  # Held-out sequences (validation and test).
  held_out: 8
  # TUM's rotation weight and memory thresholds (paper Section 4.1). These rooms turn 2-4x
  # faster than TUM's fr1/xyz, so k = 1 weighs rotation about 15x translation here; k = 0.1
  # and 0.03 taught no translation either (generator seed 1, seeds 1-3: ATE -0.02 [-0.07,
  # 0.03] and -0.01 [-0.04, 0.02] m) and lowered the rotation correlation (README).
  priors:
    k: 1.0
    theta_rot: 0.01
    theta_trans: 0.01
# Which benchmark set a run belongs to, for tables and dashboards.
bench: rooms
