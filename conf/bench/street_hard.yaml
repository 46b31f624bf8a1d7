# @package _global_
# The street set with hard frames (+experiment=ablation_bench bench=street_hard): the same
# streets as bench=street, with a fraction of the frames of every sequence, training and
# held-out alike, occluded, blurred, mis-exposed, fogged or dropped (conf/data/synthetic.yaml
# `hard`), so tracking fails at known steps and the memory has work to do. Scores split by
# hard, after-hard and clean steps (metrics `rpe_hard_*`, `rpe_after_*`, `rpe_clean_*`).
defaults:
  - street
data:
  hard:
    # Fraction of the frames that are hard, in [0, 1]; set before any run and checked on the
    # validation streets (data.seed=1), not tuned on the reported ones. What it does to
    # tracking-only's hard steps: docs/RESULTS.md#memory-and-hard-frames-issue-26
    rate: 0.15
bench: street_hard
