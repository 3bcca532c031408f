# @package _global_
# The paper's simulation corpus (Sec. 3.1): 10^4 targets of 5-20 random units on the 8x8
# board, 25 x 256 x 256 stacks at an average SNR of 15.76 dB; 400 test, the other 9600 split
# 4:1 train/val. Composed from the unit basis (linearity).
defaults:
  - override /target: units
corpus:
  name: units_paper
  n: 10000
  shard_size: 64
  dtype: float16
  workers: 2  # both cores of a 2-core machine, shards in parallel (same bytes as 1)
  split:
    test: 400
    train_val: [4, 1]
