# A tiny encoder of stride-2 3x3 convs (LeakyReLU, MSRA init), for tests and CPU smoke runs.
name: light
# Output channels of each stride-2 conv; features are at 1/2^len(channels) of the image size.
channels: [16, 32, 64]
# BatchNorm after every conv.
batch_norm: false
