# The paper's encoder (Section 3.1, as `+experiment=kitti_paper` / `tum_paper` use it):
# FlowNetS (plugin `flownets`, see flownets.yaml) at full width, without BatchNorm, with
# weights pretrained on FlyingChairs. `pretrained` is mandatory, so that a paper run never
# starts from random weights by omission: the run stops before anything is built, naming
# model.encoder.pretrained, until a value is given.
name: flownets
# Full FlowNetS channels, which the pretrained weights need.
width: 1.0
# The paper keeps FlowNet's own layers (no BatchNorm), as in FlowNetPytorch's `flownets`
# checkpoint; use true with a `flownets_bn` checkpoint.
batch_norm: false
# No BatchNorm, so none to freeze (flownets.yaml).
frozen_batch_norm: false
# Required: the FlowNetS checkpoint (FlowNetPytorch flownets/flownets_bn .pth.tar or NVIDIA
# FlowNet2-S), or `scratch` for random (MSRA) init chosen on purpose.
pretrained: ???
