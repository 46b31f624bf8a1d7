# Store every tracker state (the paper's "vanilla choice"), FIFO when the buffer is full.
name: all
# Buffer size N (default: the sequence length).
slots: ${data.seq_len}
