# No memory: the tracking-only ablation. No attention or refiner is built (their configs are
# ignored) and the absolute poses are the integrated relative poses.
name: none
