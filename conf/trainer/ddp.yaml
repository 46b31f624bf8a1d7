# Distributed data parallel over several devices and nodes (Lightning DDP): each process
# trains on its shard of the windows and validates whole sequences of its own; the drift
# and ATE errors are concatenated across processes, so the validation metrics equal one
# process's. On GPUs the backend is NCCL; `trainer.accelerator=cpu` runs CPU processes with
# gloo. Several nodes: `trainer.num_nodes=<n>` under SLURM (srun / submitit) or torchrun.
defaults:
  - default
# Lightning's DDP strategy (one process per device).
strategy: ddp
# Devices (GPUs, or CPU processes) per node.
devices: 2
# Synchronise BatchNorm statistics across processes (CUDA only: PyTorch's SyncBatchNorm does
# not run on CPU). Off by default: each process normalises over its B * (T - 1) frame pairs
# (40 at the paper's batch 4 of 11-frame windows), but of only 4 windows of consecutive
# frames: model.encoder.frozen_batch_norm keeps a pretrained encoder's statistics instead
# (and refuses sync_batchnorm, which would replace those layers).
sync_batchnorm: false
# Deterministic algorithms off: on GPUs they are slower, and DDP runs are not bit-identical
# to single-process ones anyway (the training batches are sharded differently).
deterministic: false
