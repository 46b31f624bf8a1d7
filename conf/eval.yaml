# Evaluation entry point: `python -m vo.eval ckpt_path=PATH [data=kitti data.root=...]`.
# The network is rebuilt from the checkpoint alone. The data config is the checkpoint's
# unless a data group is chosen here (`data=kitti`), in which case that dataset's config is
# used with the checkpoint's window length, stride, image size and normalisation (each can
# still be overridden, e.g. data.seq_len=11).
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
# Carry tracker/refiner states and the memory across the windows of a sequence (windows
# still overlap by one frame); false restarts them at every window, as in training.
carry_state: false
# Run the sequences frame by frame through the streaming API (vo.streaming.StreamingVO)
# instead of in windows; gives the same trajectory as the windowed run.
streaming: false
# Trajectory file format: kitti (12 numbers a row), tum (timestamped), or auto (the dataset's).
format: auto
# Umeyama alignment for ATE: se3 (metric-scale estimates), sim3 (monocular scale), scale, none.
ate_align: se3
# Windows per forward pass.
batch_size: 4
# cpu, cuda, or auto (cuda when available).
device: auto
# Write trajectory and error plots.
plots: true
# Show a progress bar per sequence.
progress: true
