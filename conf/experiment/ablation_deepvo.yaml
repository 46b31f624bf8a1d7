# @package _global_
# DeepVO-style baseline (paper Table 1): LSTM tracker over flattened features, memory none.
# python -m vo.train +experiment=ablation_deepvo
# Set model.tracker.feature_size to the encoder map size of the images (see
# conf/model/tracker/lstm.yaml: [6, 20] at the paper's 1280x384).
defaults:
  - override /variant: deepvo
experiment: ablation_deepvo
