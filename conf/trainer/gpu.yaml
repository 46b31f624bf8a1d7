# One GPU with bf16 autocast (Ampere or newer).
defaults:
  - default
accelerator: gpu
precision: bf16-mixed
deterministic: false
