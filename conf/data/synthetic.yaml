# Synthetic sequences (data=synthetic, the embedded default): procedurally rendered
# scenes with exact poses, generated on first use under `root` by vo.data.synthetic and
# then read by the real KITTI (street, car motion) or TUM (room, hand-held) loader.
# Dataset plugin (vo.registry.DATASETS) that generates and reads the sequences.
name: synthetic
# The generated dataset's folder, named by its parameters: generated on first use and
# reused by later runs with the same parameters.
root: ${paths.cache_dir}/synthetic/${.layout}_n${.sequences}_f${.frames}_s${.seed}_${.render_width}x${.render_height}
# kitti: street scenes with car-like motion; tum: rooms with hand-held 6-DoF motion.
layout: kitti
# Number of generated sequences (>= held_out + 1), generated once on first use.
# why this default: docs/RESULTS.md#choosing-the-embedded-default
sequences: 26
# Frames per generated sequence (10 Hz street, 30 Hz room).
frames: 200
# Seed of the generator: the same seed and sizes give the same images and poses.
seed: 0
# Rendered image height in pixels: the network input height, so nothing is resampled.
render_height: ${.height}
# Rendered image width in pixels.
render_width: ${.width}
# Hard frames (vo.data.synthetic.hard), recorded per sequence in hard_frames.txt. With a
# rate above 0 the dataset is generated beside root, in <root>_hard<rate>[-<kinds>].
hard:
  # Fraction of each sequence's frames that are hard, in [0, 1] (0: none, today's files).
  rate: 0.0
  # Kinds drawn from, equally likely: occlusion, blur, exposure, textureless, drop.
  kinds: [occlusion, blur, exposure, textureless, drop]
# The last held_out generated sequences are validated and tested on; the rest train.
held_out: 2
# Splits: null takes them from held_out (names follow data.sequences).
train_sequences: null
# Validation sequences (null: the last held_out ones).
val_sequences: null
# Test sequences (null: the same held-out ones).
test_sequences: null
# Frames per window.
seq_len: 11
# Take every stride-th frame (>= 1; at 384 px a street frame turns the view by about 1.5 px).
# why this default: docs/RESULTS.md#choosing-the-embedded-default
stride: 2
# Network input height in pixels (small so that the default trains on a CPU).
height: 128
# Network input width in pixels.
width: 384
# Training windows per batch.
batch_size: 4
# Evaluation windows per batch (1 when a model carries its state across windows).
eval_batch_size: 4
# DataLoader worker processes (0 loads in the training process).
num_workers: 2
# Page-locked host memory for faster copies to the GPU (only used when CUDA is available).
pin_memory: true
# Keep workers alive between epochs (only used when num_workers > 0).
persistent_workers: true
# Training windows start every train_step frames (1: at every frame) ...
train_step: 1
# ... and with random_offset each start is drawn anew within its step at every access.
random_offset: false
# Training windows drawn at random instead of one every train_step frames (the paper's TUM
# supplementary); needs train_step 1 and random_offset false.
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
# .npy memory map and reused across epochs and runs (0.15 MB a frame at 384x128).
cache:
  # Use it (off: decode the PNGs at every access).
  enabled: false
  # Where the cache files live.
  dir: ${paths.cache_dir}/frames
# Images reach the model as (x / 255 - mean) / std: per-channel RGB mean (FlowNetS's).
mean: [0.45, 0.432, 0.411]
# Per-channel RGB standard deviation (FlowNetS uses 1).
std: [1.0, 1.0, 1.0]
# The dataset's motion priors, read by the loss and the memory policy (conf/data/kitti.yaml):
# KITTI's; for layout=tum TUM's, data.priors="{k: 1.0, theta_rot: 0.01, theta_trans: 0.01}".
# why this default: docs/RESULTS.md#synthetic-motion-against-kitti-and-tum
priors:
  # Rotation weight k of the loss (KITTI's 100; see above).
  k: 100.0
  # Rotation threshold of the parallax memory policy in radians (KITTI's 0.005).
  theta_rot: 0.005
  # Translation threshold of the parallax memory policy in metres (KITTI's 0.6).
  theta_trans: 0.6
