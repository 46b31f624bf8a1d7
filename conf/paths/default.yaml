# Root of all run outputs (checkpoints, logs, metrics); ignored by git when inside the repo.
output_root: ${oc.env:VO_OUTPUT_DIR,outputs}
# Generated data and decoded-frame caches; reused across runs.
cache_dir: ${oc.env:VO_CACHE_DIR,${oc.env:HOME,.}/.cache/vo}
# This run's folder (Hydra's run dir); checkpoints, logs and results go below it.
output_dir: ${hydra:runtime.output_dir}
