"""Training: the LightningModule, its losses, callbacks, checkpoints, run folder, config checks.

- `vo.training.module`: `VOModule` (training and validation of every variant) and
  `load_module` (a checkpoint's module rebuilt from the checkpoint alone).
- `vo.training.losses`: the registered losses (paper Section 3.5 and two variants).
- `vo.training.callbacks`: loggers and callbacks built from the ``logger`` and ``callbacks``
  config groups; atomic checkpoint IO.
- `vo.training.checkpoints`: reading checkpoints as untrusted files, architecture checks.
- `vo.training.runfolder`: one run per folder; tidying a failed start.
- `vo.training.config`, `vo.training.checks`: checks of the composed config.

May import: `vo.errors`, `vo.files`, `vo.registry`, `vo.geometry`, `vo.metrics`, `vo.data`,
`vo.models`, `vo.evaluation` (validation scores like an evaluation); never `vo.results` or
the entry points.
"""
