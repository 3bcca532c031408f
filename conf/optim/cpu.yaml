# CPU trials: the paper's schedule shape with a 20x larger lr, so a few short epochs on a
# small corpus move the weights (not the paper's value).
defaults:
  - schema
lr: 1.0e-3
decay: 0.3333333333333333
