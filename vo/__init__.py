"""vo: learned monocular visual odometry (Beyond Tracking, Xue et al., CVPR 2019).

Packages by role (docs/ARCHITECTURE.md draws them):

- entry points `vo.train`, `vo.eval`, `vo.pretrain_flow`, `vo.plugins` (thin Hydra/argparse
  commands);
- `vo.data` (datasets, windows, the synthetic generator), `vo.models` (encoder, tracker,
  memory, attention, refiner), `vo.geometry` (poses, trajectories, pose files), `vo.metrics`
  (devkit drift, ATE, RPE);
- `vo.training` (the LightningModule, losses, callbacks, checkpoints), `vo.evaluation`
  (inference over sequences, scores, output files), `vo.results` (tables over runs and
  seeds, ``vo-collect``);
- `vo.registry` (plugins), `vo.errors` (user-facing errors), `vo.files` (atomic writes).
"""

from vo._moved import install

install()
