# Plain CSV metrics under <run dir>/csv/metrics.csv (no figures).
csv:
  save_dir: ${paths.output_dir}/csv
