# Evaluation entry point: `python -m vo.eval ckpt_path=PATH [data=kitti data.root=...]`.
# The network is rebuilt from the checkpoint alone (weights_only=True). Data:
# - no data group: the checkpoint's own data config (its test split); change a key of it
#   with `+data.KEY=VALUE` (the `+` because this file declares no data node);
# - `data=kitti|tum|synthetic`: that dataset's config, with the checkpoint's seq_len, stride,
#   height, width, mean and std unless set on the command line (`data.seq_len=11`).
# Every sequence of the split runs whole; outputs go to hydra.run.dir and are never
# overwritten (vo/eval.py lists them).
defaults:
  - paths: default
  - hydra: default
  - optional data: null
  - _self_

# Names the output folder (<paths.output_root>/<task_name>/runs/<time>).
task_name: eval
# The checkpoint to evaluate (a .ckpt written by `python -m vo.train`). Required.
ckpt_path: ???
# Which sequences to run: `test` (data.test_sequences) or `val` (data.val_sequences).
split: test
# Carry the tracker state and the memory across windows (the refiner restarts at each
# window: it predicts poses in its window's first frame). Runs frame by frame through
# vo.evaluation.streaming.StreamingVO; windows still overlap by one frame. false restarts the network
# at every window, as in training.
carry_state: false
# Run frame by frame through vo.evaluation.streaming.StreamingVO instead of in windows of seq_len
# frames: the same trajectory, up to float32 round-off, except the frames after the last
# regular window (the windowed run shifts its final window back to end on the last frame).
streaming: false
# Trajectory file format: kitti (12 numbers a row), tum (timestamped), or auto (the dataset's).
format: auto
# Umeyama alignment for ATE: se3 (metric-scale estimates), sim3 (monocular scale), scale, none.
ate_align: se3
# Pair distance of the translational RPE per second (s): the RMSE of the position error over
# frame pairs this far apart, per second of the pair (m/s), the paper's Table 3 metric on
# TUM, as validation's val/rpe_trans (train.yaml val.rpe_seconds). null skips it.
rpe_seconds: 1.0
# Windows per forward pass of the windowed evaluation.
batch_size: 4
# cpu, cuda, cuda:N, or auto (cuda when available).
device: auto
# Row (Table 1) or column (Table 3) name of this model in table.md.
label: Ours
# Write trajectory and drift plots.
plots: true
# Show a progress bar per sequence.
progress: true
# Also write recording.rrd, every sequence frame by frame for a 3-D viewer: null (none) or
# rerun (`rerun recording.rrd` opens it; needs `pip install -e ".[viewer]"`).
viewer: null
# Run the model with one part taken away (vo.models.probes.PROBES): none (as trained),
# integrated, no_memory, shuffled_memory or no_observation. metrics.json records it; vo-collect
# pairs it with the plain evaluation of the same checkpoint (--mean-over ckpt_path).
probe: none

hydra:
  # No .hydra/ folder: a second evaluation into the same run folder would rewrite it before
  # failing; this run's resolved config is written to config.yaml instead, never overwritten.
  output_subdir: null
