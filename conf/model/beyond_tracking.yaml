# The Beyond Tracking network (paper Section 3), assembled from registered plugins: each
# subgroup file names a plugin (`name:`) plus its keyword arguments. Ablations swap groups:
# model/memory=none (tracking only), model/attention=average|temporal|spatial_temporal.
defaults:
  # FlowNetS conv1..conv6 on stacked frame pairs (conf/model/encoder/).
  - encoder: flownets
  # ConvLSTM + SE(3) pose head giving relative poses (conf/model/tracker/).
  - tracker: convlstm
  # Which tracker states enter the memory buffer (conf/model/memory/).
  - memory: parallax
  # How the memory and the observation are re-weighted (conf/model/attention/).
  - attention: spatial_temporal
  - _self_

# The refining branch (built only when the memory policy stores something):
# [M', X'] -> two 3x3 convs -> ConvLSTM -> pose head -> absolute pose. Its ConvLSTM has the
# tracker's hidden channels, since its output guides the attention over tracker states.
refiner:
  # Output channels of the two 3x3 fusion convs; null = the tracker's hidden channels.
  fusion_channels: null
  # Kernel size of the refining ConvLSTM (odd).
  kernel_size: 3
  # Hidden channels of the absolute-pose head (3x3 conv before pooling and the linear layer).
  head_channels: 128
  # Carry the refining ConvLSTM's state from step to step (true: the paper); false starts each
  # step from zeros, so the absolute pose must come from memory + observation (issue 26).
  recurrent: true
  # Training only: probability in [0, 1) that a step's observation is zeroed per window, so the
  # refiner must take that step's motion from the memory (0: the paper; issue 26).
  observation_dropout: 0.0
  # What the pose head gives: absolute (the paper: the frame's pose), residual (a correction
  # of the tracker's accumulated pose) or step_residual (of each tracker step; issue 26).
  output: absolute
