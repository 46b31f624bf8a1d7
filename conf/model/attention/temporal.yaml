# Temporal attention only (ablation "w/o spatial attention"): softmax of cosine similarities
# over the valid slots; channels and the observation are not re-weighted. No learned
# parameters.
name: temporal
# Multiplies the cosines in the temporal softmax (an extension; 1 is the paper's).
temporal_scale: 1.0
