# Chen et al. 2019: MSE only, weights 1.0 / 0.8 / 0.6 on the 256 / 128 / 64 px heads
# (coarse to fine: 0.6, 0.8, 1.0).
defaults:
  - schema
gamma: [0.6, 0.8, 1.0]
beta: [0.0, 0.0, 0.0]
alpha: 0.0
