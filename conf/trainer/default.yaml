# Arguments of lightning.Trainer (passed through unchanged; see Lightning's docs).
# `auto` picks a GPU when one is visible and the CPU otherwise.
accelerator: auto
# Number of devices (GPUs or CPU processes) to use.
devices: 1
# Machines (nodes) in the job.
num_nodes: 1
# Optimiser steps to train for (paper: 150000 at batch 4).
max_steps: 1200
# Upper bound on epochs; -1 leaves the length to max_steps.
max_epochs: -1
# Validate every this many training batches (an int), or a fraction of an epoch.
val_check_interval: 400
# Validate after every epoch only when val_check_interval divides it; null: by steps.
check_val_every_n_epoch: null
# Log training scalars every this many steps.
log_every_n_steps: 10
# 32-true, bf16-mixed (GPU), 16-mixed ... or bf16-auto: bf16-mixed on an accelerator and on
# a CPU with AMX-bf16 (Linux /proc/cpuinfo flags; AVX512-BF16 alone is no faster than
# float32, vo.training.config.CPU_BF16_FAST), else 32-true; the log says which and why, and the
# run's config.yaml stores the choice (vo.training.config.select_precision).
# Pose vectors and the loss stay float32 (vo.geometry.lie.full_precision); 32-true for float32
# everywhere. why bf16-auto: docs/RESULTS.md#precision-and-step-speed
precision: bf16-auto
# Clip the global gradient norm (0 or null disables).
gradient_clip_val: 1.0
# torch.use_deterministic_algorithms. Off: on the CPU a run already repeats for a given seed
# and thread count (tested, resume after a kill included); true on GPUs for bit-identical
# reruns, at a cost: docs/RESULTS.md#precision-and-step-speed
deterministic: false
# Run one batch of train/val to smoke-test a config.
fast_dev_run: false
# Sanity-check validation batches before training (0 skips).
num_sanity_val_steps: 0
# Show the progress bar.
enable_progress_bar: true
# Whole-sequence validation needs each sequence on one process; the data module supplies
# its own sequence-sharding sampler, so Lightning must not wrap it in a DistributedSampler.
use_distributed_sampler: false
