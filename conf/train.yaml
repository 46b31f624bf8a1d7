# Training entry point: `python -m vo.train [overrides]`.
# With no overrides this is the embedded default: a small full model (tracking, memory,
# refining with spatial-temporal attention) trained on generated synthetic street
# sequences on CPU in a few minutes. The paper's settings are `+experiment=kitti_paper`.
defaults:
  - data: synthetic
  - model: beyond_tracking
  # Which of the paper's four model variants (full, tracking, temp, spat); sets model groups.
  - variant: full
  - loss: paper
  - optim: adam
  - trainer: default
  - logger: tensorboard
  - callbacks: default
  - paths: default
  - hydra: default
  - _self_

# Names the output folder (<paths.output_root>/<task_name>/...) and the run in dashboards.
task_name: train
# Seed for python, numpy and torch (and dataloader workers); same seed + config = same run.
seed: 42
# Resume: a checkpoint path, or `last` for <run dir>/checkpoints/last.ckpt (rerun with the
# same `hydra.run.dir=` as the interrupted run). null starts fresh. The checkpoint's weights
# must fit this config's network (the error lists the model settings it was trained with).
ckpt_path: null
# A run folder (hydra.run.dir) that already holds a run is refused unless this run resumes
# it (ckpt_path=last, or a checkpoint inside it); true deletes that run's outputs
# (config.yaml, .hydra/, checkpoints/, results.json, trajectories/, logger folders) and
# trains afresh there.
overwrite: false
# Free-form tags attached to the run in dashboards. The run adds the experiment and variant
# names and `scratch` (encoder trained from random weights, model.encoder.pretrained=scratch);
# the stored config (config.yaml, checkpoint, TensorBoard/CSV hparams) holds the full list.
tags: []
# Name of the experiment file in use; experiment files set it, dashboards group by it.
experiment: default
# What to do when the loss of a batch is NaN or infinite: `raise` stops the run naming the
# step, sequences and frames of the batch; `skip` drops that batch (counted and logged).
nonfinite_loss: raise
# Whole-sequence validation (window predictions chained per held-out sequence).
val:
  # Umeyama alignment of the ATE: se3 (the model predicts metric scale), sim3, scale, none.
  ate_align: se3
  # Pair distance of the translational RPE (s): val/rpe_trans is the RMSE of the position
  # error over pairs this far apart, per second (m/s), the paper's Table 3 metric on TUM.
  rpe_seconds: 1.0
  # Log a top-view trajectory figure (model, constant-velocity baseline, ground truth) of
  # every validation sequence to the loggers that take images (TensorBoard, wandb).
  figures: true
# Validate whole held-out sequences after training and print model vs constant-velocity
# baseline drift/ATE; the numbers are also written to <run dir>/results.json.
report: true

# The embedded default, small enough for 2 CPU cores: FlowNetS at an eighth of its channels
# (paper: model.encoder.width=1.0, see kitti_paper), five-frame windows (paper: 11) of every
# second frame (conf/data/synthetic.yaml), 1200 steps at ten times the paper's lr, halving
# every 480 steps, no weight decay (paper: 4e-4, which kitti_paper/tum_paper keep).
# why these defaults: docs/RESULTS.md#choosing-the-embedded-default
data:
  seq_len: 5
model:
  encoder:
    width: 0.125
optim:
  lr: 1.0e-3
  step_size: 480
  weight_decay: 0.0

hydra:
  # No .hydra/ written by Hydra before the run starts: it would rewrite another run's before
  # vo.train refuses that folder. vo.train writes .hydra/ itself once the folder is its own.
  output_subdir: null
  run:
    # One folder per run, named by its start time; under SLURM by its job
    # (slurm-<SLURM_JOB_ID>, vo.train.slurm_run_name), so that a requeued job, which reruns
    # its command, continues in the folder and from the checkpoint of its first start.
    dir: ${paths.output_root}/${task_name}/runs/${vo.slurm_run:${now:%Y-%m-%d_%H-%M-%S}}
