# KITTI odometry (data=kitti): <root>/sequences/<XX>/image_0..3/%06d.png, calib.txt,
# times.txt (optional: 10 Hz assumed) and <root>/poses/<XX>.txt. Paper: Section 4.1.
# Dataset plugin (vo.registry.DATASETS) that reads the sequences.
name: kitti
# The odometry dataset folder (the one holding sequences/ and poses/); must be set.
root: ???
# Camera folder: image_2 = left colour (the paper's input), image_0 = left grey (replicated
# to 3 channels). Poses are the official camera-0 poses for every camera.
camera: image_2
# Frames per window (the paper's 11; swept with data.seq_len=5,7,9,11).
seq_len: 11
# Take every stride-th frame (1 = the 10 Hz sequence as recorded).
stride: 1
# Network input height in pixels (paper: 384); intrinsics are scaled to match.
height: 384
# Network input width in pixels (paper: 1280).
width: 1280
# Training sequences, quoted (paper: 00, 02, 08, 09; tests 03-07, 10). It names no validation
# set, so 07 (a test sequence) is monitored: do not pick checkpoints by it for test numbers.
train_sequences: ["00", "02", "08", "09"]
# Validated during training, whole and in order.
val_sequences: ["07"]
# Evaluated by `trainer.test` / vo.eval; sequences without poses (11-21) only for inference.
test_sequences: ["03", "04", "05", "06", "07", "10"]
# Training windows per batch (paper: 4).
batch_size: 4
# Evaluation windows per batch (1 when a model carries its state across windows).
eval_batch_size: 4
# DataLoader worker processes (0 loads in the training process).
num_workers: 4
# Page-locked host memory for faster copies to the GPU (only used when CUDA is available).
pin_memory: true
# Keep workers alive between epochs (only used when num_workers > 0).
persistent_workers: true
# Training windows start every train_step frames (1: at every frame) ...
train_step: 1
# ... and with random_offset each start is drawn anew within its step at every access.
random_offset: false
# Training windows drawn at random instead of one every train_step frames (the paper's TUM
# supplementary's 16578 "short sequences"); needs train_step 1 and random_offset false.
train_windows:
  # Windows per epoch, shared among the training sequences in proportion to their length
  # (null: a window at every train_step-th frame, as above).
  count: null
  # Least frames between the first frames of two drawn windows of one sequence: two
  # windows then share at most (seq_len - 1) * stride + 1 - min_gap frames (1: distinct).
  min_gap: 1
  # Draw a new set of windows every epoch (true), or one set per run seed used for every
  # epoch (false: a fixed training set, as the paper's).
  per_epoch: false
# Training-only augmentation (the paper uses none).
augment:
  # Probability that a window is time-reversed (a valid window with inverted motion).
  reverse_prob: 0.0
  # Probability that a window gets photometric jitter (one draw for all its frames).
  jitter_prob: 0.0
  # Brightness factor uniform in [1 - v, 1 + v].
  brightness: 0.2
  # Contrast factor (blend with the mean grey level) uniform in [1 - v, 1 + v].
  contrast: 0.2
  # Saturation factor (blend with the grey image) uniform in [1 - v, 1 + v].
  saturation: 0.2
# Decoded-frame cache: resized uint8 frames stored once per (sequence, camera, size) as a
# .npy memory map and reused across epochs and runs (1.5 MB a frame at 1280x384).
cache:
  # Use it (off: decode the PNGs at every access).
  enabled: false
  # Where the cache files live.
  dir: ${paths.cache_dir}/frames
# Images reach the model as (x / 255 - mean) / std: per-channel RGB mean (FlowNetS's).
mean: [0.45, 0.432, 0.411]
# Per-channel RGB standard deviation (FlowNetS uses 1).
std: [1.0, 1.0, 1.0]
# The dataset's motion priors (paper Section 4.1), read by the loss (loss.k: ${data.priors.k})
# and the memory policy by interpolation; not arguments of the dataset plugin.
priors:
  # Rotation weight k of the loss (paper: 100 on KITTI).
  k: 100.0
  # Rotation threshold of the parallax memory policy in radians (paper: 0.005 rad, 0.6 m).
  theta_rot: 0.005
  # Translation threshold of the parallax memory policy in metres.
  theta_trans: 0.6
