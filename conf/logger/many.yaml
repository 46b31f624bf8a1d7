# TensorBoard, CSV and wandb at once (or pick any set with `logger=[tensorboard,wandb]`).
defaults:
  - tensorboard
  - csv
  - wandb
