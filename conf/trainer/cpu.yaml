# Force the CPU even when a GPU is visible.
defaults:
  - default
accelerator: cpu
