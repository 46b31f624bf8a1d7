# TUM RGB-D (data=tum): <root>/<sequence>/rgb.txt, rgb/*.png, groundtruth.txt. Frames are
# associated with poses as TUM's associate.py does; frames without a pose are dropped.
# Dataset plugin (vo.registry.DATASETS) that reads the sequences.
name: tum
# The folder holding the rgbd_dataset_freiburg* sequence folders; must be set.
root: ???
# Which Kinect's intrinsics: auto (from 'freiburgN' in each sequence name) or freiburg1|2|3;
# a sequence folder's camera.txt ('width height fx fy cx cy', vo.data.synthetic's) wins.
camera: auto
# fx, fy, cx, cy in pixels of the 640x480 colour images per camera (TUM's calibration
# page); override an entry to use other values.
intrinsics:
  # Kinect of the fr1 sequences (its images are distorted; no undistortion is applied).
  freiburg1: [517.3, 516.5, 318.6, 255.3]
  # Kinect of the fr2 sequences (distorted, like fr1).
  freiburg2: [520.9, 521.0, 325.1, 249.7]
  # Asus Xtion of the fr3 sequences (images already undistorted).
  freiburg3: [535.4, 539.2, 320.1, 247.6]
# Seconds added to ground-truth stamps before association (associate.py --offset).
offset: 0.0
# Largest |t_rgb - t_gt| of an association in seconds, strict (associate.py default 0.02).
max_difference: 0.02
# Frames per window (the paper's 11).
seq_len: 11
# Take every stride-th associated frame (1 = the 30 Hz sequence as recorded).
stride: 1
# Network input height in pixels (480: native, no resampling); intrinsics scale to match.
height: 480
# Network input width in pixels (640: native).
width: 640
# Training sequences: the 19 of the paper's supplementary table (by frame count its fr1/coke,
# fr1/sitting_helfsphere, fr2/large_cabinet are freiburg2_coke, freiburg3_sitting_halfsphere, ...).
train_sequences:
  - rgbd_dataset_freiburg1_360
  - rgbd_dataset_freiburg1_floor
  - rgbd_dataset_freiburg1_room
  - rgbd_dataset_freiburg1_desk
  - rgbd_dataset_freiburg1_desk2
  - rgbd_dataset_freiburg2_xyz
  - rgbd_dataset_freiburg1_plant
  - rgbd_dataset_freiburg1_teddy
  - rgbd_dataset_freiburg2_coke
  - rgbd_dataset_freiburg3_teddy
  - rgbd_dataset_freiburg2_flowerbouquet
  - rgbd_dataset_freiburg3_sitting_xyz
  - rgbd_dataset_freiburg3_sitting_halfsphere
  - rgbd_dataset_freiburg2_pioneer_slam
  - rgbd_dataset_freiburg2_pioneer_slam2
  - rgbd_dataset_freiburg3_nostructure_notexture_far
  - rgbd_dataset_freiburg3_nostructure_texture_far
  - rgbd_dataset_freiburg3_structure_notexture_near
  - rgbd_dataset_freiburg3_structure_texture_near
# Validated during training: one of the test sequences (the paper names no validation set).
val_sequences:
  - rgbd_dataset_freiburg3_structure_texture_far
# Test sequences: the 10 of the paper's supplementary table.
test_sequences:
  - rgbd_dataset_freiburg2_desk
  - rgbd_dataset_freiburg2_360_kidnap
  - rgbd_dataset_freiburg2_pioneer_360
  - rgbd_dataset_freiburg2_pioneer_slam3
  - rgbd_dataset_freiburg3_large_cabinet
  - rgbd_dataset_freiburg3_sitting_static
  - rgbd_dataset_freiburg3_nostructure_notexture_near_withloop
  - rgbd_dataset_freiburg3_nostructure_texture_near_withloop
  - rgbd_dataset_freiburg3_structure_notexture_far
  - rgbd_dataset_freiburg3_structure_texture_far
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
  # Windows per epoch, shared among the training sequences by length (null: one at every
  # train_step-th frame). Paper: 16578, 57% of the 29079 11-frame starts in its 29269 frames.
  count: 16578
  # Least frames between the first frames of two drawn windows of one sequence (>= 1: 1 is
  # distinct starts, the paper's count needs it: with 2 only 14545 windows fit).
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
# .npy memory map and reused across epochs and runs (0.9 MB a frame at 640x480).
cache:
  # Use it (off: decode the PNGs at every access).
  enabled: false
  # Where the cache files live.
  dir: ${paths.cache_dir}/frames
# Images reach the model as (x / 255 - mean) / std: per-channel RGB mean (FlowNetS's).
mean: [0.45, 0.432, 0.411]
# Per-channel RGB standard deviation (FlowNetS uses 1).
std: [1.0, 1.0, 1.0]
# The dataset's motion priors (paper Section 4.1), read by the loss and the memory policy by
# interpolation (conf/loss/paper.yaml, conf/model/memory/parallax.yaml).
priors:
  # Rotation weight k of the loss (paper: 1 on TUM RGB-D).
  k: 1.0
  # Rotation threshold of the parallax memory policy in radians (paper: 0.01 rad, 0.01 m).
  theta_rot: 0.01
  # Translation threshold of the parallax memory policy in metres.
  theta_trans: 0.01
