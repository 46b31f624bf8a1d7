# @package _global_
# The ablation benchmark's room set (+experiment=ablation_bench bench=rooms): synthetic
# TUM-like hand-held motion in rooms (30 Hz), scored like the paper's Table 3 (translational
# RPE in m/s, val/rpe_trans) and ATE. 24 generated sequences of 200 frames: 16 train, the last
# 8 held out (53 s of camera motion). Results: docs/RESULTS.md#ablation-benchmark-rooms.
data:
  layout: tum
  # Generated sequences; the last held_out ones are validated on.
  # why this default: docs/RESULTS.md#room-probes-why-the-rooms-are-not-learned
  sequences: 24
  # Frames per sequence (6.7 s at 30 Hz).
  frames: 200
  # Held-out sequences (validation and test).
  held_out: 8
  # TUM's rotation weight and memory thresholds (paper Section 4.1: k = 1, 0.01 rad, 0.01 m).
  # why this default: docs/RESULTS.md#room-probes-why-the-rooms-are-not-learned
  priors:
    k: 1.0
    theta_rot: 0.01
    theta_trans: 0.01
# Which benchmark set a run belongs to, for tables and dashboards.
bench: rooms
