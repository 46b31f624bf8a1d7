# Where Hydra puts each run: under paths.output_root, one folder per run (or per multirun job).
run:
  dir: ${paths.output_root}/${task_name}/runs/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${paths.output_root}/${task_name}/multiruns/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  # Keep the working directory: paths in overrides resolve against where the user ran.
  chdir: false
