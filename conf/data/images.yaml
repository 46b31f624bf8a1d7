# Your own frames (data=images): python -m vo.eval ckpt_path=CKPT data=images data.path=DIR
# The folder's PNG/JPEG files in name order, run frame by frame through StreamingVO; the
# trajectory is written in KITTI and TUM formats with a top-view plot. No ground truth:
# nothing is scored. Every frame must have the first frame's size (checked before the run).
# Dataset plugin (vo.registry.DATASETS).
name: images
# The folder of .png / .jpg / .jpeg frames (other files are ignored). Required.
path: ???
# [fx, fy, cx, cy] in pixels of the native frames; null: fx = fy = 1.2 * the larger image
# side, principal point at the centre (the network itself does not read intrinsics).
intrinsics: null
# Frames per second: names like 1305031102.175304.png are times in seconds; integer names
# (000123.png) are frame numbers, time = number / fps; other names, index / fps.
fps: 10.0
# Frames per window: the checkpoint's (vo.eval keeps seq_len, stride, height, width, mean
# and std from the checkpoint unless set on the command line).
seq_len: 11
# Take every stride-th frame (e.g. 3 for a 30 fps video and a network trained at 10 Hz).
stride: 1
# Network input height in pixels (the checkpoint's); frames are resized to it.
height: 128
# Network input width in pixels (the checkpoint's); a frame of another aspect ratio is
# stretched (a warning says so).
width: 384
# One sequence, named after the folder; null runs it (only test: there is no ground truth).
train_sequences: null
# No validation: without ground truth there is nothing to score.
val_sequences: null
# null: the folder itself.
test_sequences: null
# Unused (no training on this source); kept because every data config has it.
batch_size: 1
# Unused: this source is evaluated frame by frame.
eval_batch_size: 1
# DataLoader worker processes (0: frames are decoded in the evaluating process).
num_workers: 0
# Page-locked host memory (only used when CUDA is available).
pin_memory: false
# Keep workers alive between epochs (only used when num_workers > 0).
persistent_workers: false
# Unused (no training on this source).
train_step: 1
# Unused (no training on this source).
random_offset: false
# Unused (no training on this source): no augmentation.
augment:
  # Probability that a window is time-reversed.
  reverse_prob: 0.0
  # Probability that a window gets photometric jitter.
  jitter_prob: 0.0
  # Brightness factor range.
  brightness: 0.0
  # Contrast factor range.
  contrast: 0.0
  # Saturation factor range.
  saturation: 0.0
# Decoded-frame cache: off (frames are read once, in order).
cache:
  # Caching pays only when frames are read more than once.
  enabled: false
  # Where cache files would live.
  dir: ${paths.cache_dir}/frames
# Images reach the model as (x / 255 - mean) / std: the checkpoint's.
mean: [0.45, 0.432, 0.411]
# Per-channel RGB standard deviation: the checkpoint's.
std: [1.0, 1.0, 1.0]
# No motion priors (conf/data/kitti.yaml): this source only runs through vo.eval, which takes
# the memory settings from the checkpoint; a training on it stops naming this.
priors: null
