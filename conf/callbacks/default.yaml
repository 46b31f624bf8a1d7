# Checkpointing: <run dir>/checkpoints/last.ckpt after every `every_n_train_steps` steps
# (written atomically, so a killed run resumes from the last complete one) plus the best by
# `monitor`.
checkpoint:
  # Save every this many optimiser steps.
  every_n_train_steps: 100
  # Metric that ranks checkpoints (ATE exists for any sequence length; t_rel needs 100 m);
  # null keeps only last.ckpt.
  monitor: val/ate
  # min or max of `monitor`.
  mode: min
  # How many best checkpoints to keep besides last.ckpt.
  save_top_k: 1
# Log the learning rate every step.
lr_monitor: true
