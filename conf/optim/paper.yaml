# Paper: Adam, lr(epoch) = 5e-5 / (1 + epoch / 3).
defaults:
  - schema
lr: 5.0e-5
decay: 0.3333333333333333
