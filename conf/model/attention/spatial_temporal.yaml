# The paper's attention (3.4): temporal softmax of cosine similarities over the valid memory
# slots times per-channel weights (C * softmax over channels, mean 1), guided by the last
# refined output; the observation gets the same channel weighting. No learned parameters.
name: spatial_temporal
# Multiplies the cosines in the temporal softmax (an extension; 1 is the paper's). At 1 the
# weights of slots that all resemble the guide are nearly uniform (vo/models/attention.py).
temporal_scale: 1.0
# Multiplies the cosines in the channel softmaxes (an extension; 1 is the paper's).
channel_scale: 1.0
