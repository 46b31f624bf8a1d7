# @package _global_
# The ablation benchmark's street set (+experiment=ablation_bench): synthetic KITTI-like
# driving, scored like the paper's Table 1 (KITTI drift t_rel / r_rel) and ATE. 24 generated
# sequences of 200 frames (10 Hz): 16 train, the last 8 held out (about 1.3 km of path, so
# drift has about 50 segments of 100 m).
data:
  layout: kitti
  # Generated sequences; the last held_out ones are validated on. 72 (64 training streets)
  # changed t_rel by +0.7 [-8.6, 10.1] on generator seed 1 (README, "Ablation benchmark").
  sequences: 24
  # Frames per sequence (20 s at 10 Hz, 120-230 m).
  frames: 200
  # Held-out sequences (validation and test).
  held_out: 8
  # KITTI's rotation weight and memory thresholds fit the street motion (conf/data/synthetic.yaml).
  priors:
    k: 100.0
    theta_rot: 0.005
    theta_trans: 0.6
# Which benchmark set a run belongs to, for tables and dashboards.
bench: street
