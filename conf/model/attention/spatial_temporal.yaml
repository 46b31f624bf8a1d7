# The paper's attention (3.4): temporal softmax of cosine similarities over the valid memory
# slots times per-channel weights (C * softmax over channels, mean 1), guided by the last
# refined output; the observation gets the same channel weighting. No parameters.
name: spatial_temporal
