# Learned attention (an extension, issue 26; not the paper's): the guide and every memory slot
# are mapped by 1x1 convs (query, key) and the temporal weights are a softmax of their cosines
# times a learned temperature; M' is the weighted sum of the slots, X' = X (no channel weights).
# The paper's raw cosine compares the refiner's features with the tracker's, which nothing
# aligns (measured: docs/RESULTS.md#memory-and-hard-frames-issue-26).
name: learned
# Channels of the query and key projections.
key_channels: 64
# Initial temperature multiplying the cosines (learned from there; 1 is the paper's fixed scale).
init_scale: 10.0
