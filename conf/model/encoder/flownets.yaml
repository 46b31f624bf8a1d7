# FlowNetS conv1..conv6 (paper 3.1): a frame pair stacked on channels (6) -> 1024*width
# channels at 1/64 of the image size; LeakyReLU(0.1), MSRA init.
name: flownets
# Channel multiplier: 1.0 is FlowNetS (the paper); 0.125 is the small CPU default that
# conf/train.yaml sets. Pretrained weights need 1.0.
width: 1.0
# BatchNorm after every conv (FlowNetPytorch's flownets_bn); must match a pretrained
# checkpoint (flownets and NVIDIA FlowNet2-S have none).
batch_norm: true
# BatchNorm normalises with its running statistics in training too and never updates them
# (scale and shift still learn): those of the pretrained checkpoint. A batch of a few windows
# of consecutive frames has statistics far from the running ones evaluation uses; needs
# batch_norm.
frozen_batch_norm: false
# Path of a FlowNetS checkpoint (FlowNetPytorch flownets/flownets_bn .pth.tar or NVIDIA
# FlowNet2-S); every conv layer must load or the run stops. null = MSRA init; `scratch` =
# MSRA init chosen on purpose (the paper experiments set ??? here, so a value is required).
pretrained: null
