# Distributed data parallel over several devices and nodes (Lightning DDP). On GPUs the
# backend is NCCL; `trainer.accelerator=cpu` runs it on CPU processes with gloo.
defaults:
  - default
strategy: ddp
# Devices per node.
devices: 2
# BatchNorm statistics synchronised across processes (only matters for *_bn encoders).
sync_batchnorm: true
deterministic: false
