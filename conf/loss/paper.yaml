# The paper's loss (3.5): 1/t sum of relative errors + sum of 1/i-weighted absolute errors,
# each |dt| + k |dw| (Euclidean norms of translation and rotation-vector differences).
name: paper
# Rotation weight k (KITTI 100, TUM 1): the dataset's prior (data.priors, conf/data/kitti.yaml).
k: ${data.priors.k}
# Without a refiner (memory none: variant=tracking, variant=deepvo), whether L_global also
# applies to the integrated relative poses. Default false, the paper's reading: "Our model
# learns relative and absolute poses in the Tracking and Refining modules separately"
# (Section 3.5), and its tracking baseline is "our model removing the Memory and Refining
# modules, similar to DeepVO" (4.4): the tracker is trained by L_local alone, as it is
# inside the full model, so the ablation removes memory and refining and nothing else.
# true: L_global on the integrated poses as well (this project's behaviour before the
# option), an extra drift signal the full model's tracker never gets. With a refiner the
# global term always applies to the refined poses.
integrated_global: false
