# Store every `every`-th tracker state (steps 0, every, 2*every, ...), FIFO when full.
name: interval
# Steps between two stored states (1 stores all of them).
every: 2
# Buffer size N (default: the sequence length).
slots: ${data.seq_len}
