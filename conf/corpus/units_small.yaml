# @package _global_
# A CPU-sized units corpus for tests and trials: 64 targets, 25 x 32 x 32 stacks.
defaults:
  - override /target: units
corpus:
  name: units_small
  n: 64
  shard_size: 8
  dtype: float32
  store_clean: true
  split:
    test: 8
    train_val: [4, 1]
scene:
  camera:
    resolution: [32, 32]
