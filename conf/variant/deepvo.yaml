# @package _global_
# DeepVO-style baseline (the paper's Table 1 compares with DeepVO): the same encoder, an
# LSTM over the flattened features (conf/model/tracker/lstm.yaml) instead of the ConvLSTM,
# no memory and so no refining branch; absolute poses are the integrated relative poses.
# Trained with the same loss as the other variants (loss.integrated_global=false: L_local).
defaults:
  - override /model/tracker: lstm
  - override /model/memory: none
variant: deepvo
