# @package _global_
# The paper's sequence-length study (supplementary Tables): 5, 7, 9 and 11-frame windows.
# python -m vo.train -m +experiment=seq_len_sweep
hydra:
  sweeper:
    params:
      data.seq_len: 5,7,9,11
experiment: seq_len_sweep
