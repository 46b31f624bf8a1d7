"""vo: learned monocular visual odometry (Beyond Tracking, Xue et al., CVPR 2019)."""
