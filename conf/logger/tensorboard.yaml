# TensorBoard event files under <run dir>/tensorboard (`tensorboard --logdir outputs`).
tensorboard:
  # Folder of the event files, inside the run folder.
  save_dir: ${paths.output_dir}/tensorboard
