# The paper's key-frame rule (3.3): store the tracker state when the motion since the last
# stored slot (poses integrated from predicted relative poses, detached) reaches a threshold.
name: parallax
# Rotation threshold in radians on the angle of the relative rotation (KITTI 0.005, TUM 0.01):
# the dataset's prior (data.priors, conf/data/kitti.yaml).
theta_rot: ${data.priors.theta_rot}
# Translation threshold in metres on the distance between positions (KITTI 0.6, TUM 0.01).
theta_trans: ${data.priors.theta_trans}
# any: store when either threshold is reached (the paper's reading); all: both must be.
mode: any
# Buffer size N (paper: the sequence length); the oldest slot is dropped when full (FIFO).
slots: ${data.seq_len}
# Which states a view is refined against. window (the paper, Section 3.4: "Once the Memory is
# constructed, the Refining module estimates the absolute pose of each view"): the policy runs
# over the whole window first, then every view is refined against that buffer, so later frames
# refine earlier poses. causal: only the states stored up to the current frame, for online
# output as each frame arrives (vo.evaluation.streaming.StreamingVO emits per frame).
scope: window
