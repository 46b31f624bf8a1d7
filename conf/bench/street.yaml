# @package _global_
# The ablation benchmark's street set (+experiment=ablation_bench): synthetic KITTI-like
# driving, scored like the paper's Table 1 (KITTI drift t_rel / r_rel) and ATE. 24 generated
# sequences of 200 frames (10 Hz): 16 train, the last 8 held out (about 1.3 km of path, so
# drift has about 50 segments of 100 m). Results: docs/RESULTS.md#ablation-benchmark-streets-run-b.
data:
  layout: kitti
  # Generated sequences; the last held_out ones are validated on.
  # why this default: docs/RESULTS.md#ablation-benchmark-settings
  sequences: 24
  # Frames per sequence (20 s at 10 Hz, 120-230 m).
  frames: 200
  # Held-out sequences (validation and test).
  held_out: 8
  # KITTI's rotation weight and memory thresholds (paper: k = 100, 0.005 rad, 0.6 m), which
  # fit the synthetic street motion (conf/data/synthetic.yaml).
  priors:
    k: 100.0
    theta_rot: 0.005
    theta_trans: 0.6
# Which benchmark set a run belongs to, for tables and dashboards.
bench: street
