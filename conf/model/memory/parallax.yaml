# The paper's key-frame rule (3.3): store the tracker state when the motion since the last
# stored slot (poses integrated from predicted relative poses, detached) reaches a threshold.
name: parallax
# Rotation threshold in radians on the angle of the relative rotation (KITTI 0.005, TUM 0.01).
theta_rot: ${data.theta_rot}
# Translation threshold in metres on the distance between positions (KITTI 0.6, TUM 0.01).
theta_trans: ${data.theta_trans}
# any: store when either threshold is reached (the paper's reading); all: both must be.
mode: any
# Buffer size N (paper: the sequence length); the oldest slot is dropped when full (FIFO).
slots: ${data.seq_len}
