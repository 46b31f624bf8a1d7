# Tracking (paper 3.2): a stateful ConvLSTM over encoder features (forget-gate bias 1, MSRA
# init) and the SE(3) pose head giving one relative 6-vector [t, w] per frame pair.
name: convlstm
# ConvLSTM channels; null = the encoder's output channels (the paper). Other values make the
# refiner map the observation to these channels with a learned 1x1 conv before attention.
hidden_channels: null
# Kernel size of the ConvLSTM gate convolution (odd).
kernel_size: 3
# Hidden channels of the relative-pose head (3x3 conv before pooling and the linear layer).
head_channels: 128
