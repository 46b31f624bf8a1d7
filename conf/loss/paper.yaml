# The paper's loss (3.5): 1/t sum of relative errors + sum of 1/i-weighted absolute errors,
# each |dt| + k |dw| (Euclidean norms of translation and rotation-vector differences).
name: paper
# Rotation weight k (KITTI 100, TUM 1), from the data config.
k: ${data.k}
