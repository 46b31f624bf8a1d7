# Store every tracker state (the paper's "vanilla choice"), FIFO when the buffer is full.
name: all
# Buffer size N (default: the sequence length).
slots: ${data.seq_len}
# Which states a view is refined against. window (the paper, Section 3.4: "Once the Memory is
# constructed, the Refining module estimates the absolute pose of each view"): the policy runs
# over the whole window first, then every view is refined against that buffer, so later frames
# refine earlier poses. causal: only the states stored up to the current frame, for online
# output as each frame arrives (vo.evaluation.streaming.StreamingVO emits per frame).
scope: window
