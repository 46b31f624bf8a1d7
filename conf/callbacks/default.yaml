# Checkpointing: <run dir>/checkpoints/last.ckpt after every `every_n_train_steps` steps,
# from the first steps on whatever `monitor` is, plus the best by `monitor` (step<N>.ckpt),
# ranked after each validation. Every checkpoint is written to a temporary file in the same
# folder, fsynced and renamed: a kill or a full disk never damages the previous one, so a
# killed run resumes from the last complete checkpoint.
checkpoint:
  # Save last.ckpt every this many optimiser steps.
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
# From this optimiser step on, the network's BatchNorm layers (the encoder's: no other
# part has any) normalise with their running statistics, as evaluation does, and stop
# updating them, so the last steps train the network the evaluation runs
# (vo.training.callbacks.BatchNormFreeze; needs model.encoder.batch_norm). A batch of 4 windows of
# consecutive frames has statistics unlike the running ones. null: batch statistics
# throughout (model.encoder.frozen_batch_norm=true freezes from the start instead, as the
# ablation benchmark's pretrained encoders do). Off by default:
# docs/RESULTS.md#choosing-the-embedded-default
freeze_batch_norm_at: null
# Log weights/<part>_max_abs (encoder, tracker, refiner, attention) every
# trainer.log_every_n_steps steps and warn when a part's weights have decayed to zero
# (vo.training.callbacks.WeightWatch); null turns it off.
weight_watch:
  # A part whose largest weight is below this is reported as collapsed (an empty mapping
  # takes vo.training.callbacks.COLLAPSED, the same 1e-6).
  threshold: 1.0e-6
# Log grad/<part>_norm (encoder, tracker, attention, the refiner's fusion split into its
# memory and observation inputs, cell, head) every every_n_steps optimiser steps, before
# clipping (vo.training.gradients.GradientNorms): whether the loss trains the memory path.
# null (the default) turns it off; on: +callbacks.grad_norms.every_n_steps=50.
grad_norms: null
# Ctrl-C (SIGINT) and SIGTERM during training save checkpoints/last.ckpt at the step in
# progress and stop with exit status 130 / 143, printing the command that resumes the run
# (vo.training.callbacks.GracefulStop); under SLURM so does the requeue signal, which then requeues
# the job, and the requeued job resumes from that checkpoint in the same run folder.
interrupt:
  # The signal SLURM sends ahead of a preemption or the time limit (sbatch
  # --signal=SIGUSR1@90); null: the launcher's, SIGUSR2 under hydra/launcher=submitit_slurm
  # (its SUBMITIT_PREEMPT_SIGNAL), else Lightning's SIGUSR1.
  requeue_signal: null
