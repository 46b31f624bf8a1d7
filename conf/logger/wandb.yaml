# Weights & Biases. Offline by default: runs are written under <run dir>/wandb and can be
# uploaded later with `wandb sync <run dir>/wandb/offline-run-*`. Set WANDB_MODE=online (or
# mode: online) to stream; without W&B credentials the run then stops at once and says so
# (it never prompts for a key).
wandb:
  # Project the run belongs to.
  project: vo
  # offline | online | disabled | shared; the WANDB_MODE environment variable wins when set.
  mode: ${oc.env:WANDB_MODE,offline}
  # Folder for wandb's files, inside the run folder.
  save_dir: ${paths.output_dir}
  # Runs of one multirun share a group (its sweep folder); single runs group by experiment.
  group: ${experiment}
  # Team or user; null uses wandb's default.
  entity: null
