# Plain CSV metrics under <run dir>/csv/metrics.csv (scalars only: no figures).
csv:
  # Folder of metrics.csv and hparams.yaml, inside the run folder.
  save_dir: ${paths.output_dir}/csv
