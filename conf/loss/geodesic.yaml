# The paper's loss with rotation errors measured as the geodesic angle of R_pred^T R_true.
name: geodesic
# Rotation weight k (KITTI 100, TUM 1): the dataset's prior (data.priors, conf/data/kitti.yaml).
k: ${data.priors.k}
# Without a refiner, whether L_global also applies to the integrated poses (see
# conf/loss/paper.yaml: false, the paper's reading, trains the tracker by L_local alone).
integrated_global: false
