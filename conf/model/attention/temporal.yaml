# Temporal attention only (ablation "w/o spatial attention"): softmax of cosine similarities
# over the valid slots; channels and the observation are not re-weighted. No parameters.
name: temporal
