# DeepVO-style tracking (Wang et al. 2017, compared in the paper's Table 1): the encoder map
# of each frame pair, flattened, into a stacked LSTM, then a fully connected layer giving the
# relative 6-vector [t, w]. Goes with memory none: variant=deepvo (conf/variant/deepvo.yaml).
name: lstm
# Encoder map size [h, w] that is flattened into the LSTM input (channels * h * w features).
# The map is average-pooled to this grid first, which is the identity (DeepVO's flattening)
# when it already has this size: FlowNetS (stride 64) gives [ceil(H/64), ceil(W/64)], [2, 6]
# for the default 384x128 images, [6, 20] for the paper's 1280x384 (set it with the image
# size). Fixed here rather than inferred at the first call, so that every parameter has its
# shape when the network is built (optimiser, DDP, checkpoint shape checks).
feature_size: [2, 6]
# LSTM units per layer (DeepVO: 1000); also the tracker's output channels.
hidden_channels: 1000
# Stacked LSTM layers (DeepVO: 2).
layers: 2
# Dropout between the LSTM layers (DeepVO's paper gives no value; 0 = none).
dropout: 0.0
# Hidden units of the pose layer: null = one linear layer from the LSTM output to the
# 6-vector (DeepVO); a number adds a hidden layer of that size (LeakyReLU) before it.
head_channels: null
