# Chen et al. 2019 (steady-state NLOS) UNet variant at the paper's size: tanh heads (rescaled
# to [0, 1]), dropout 0.5 on the three innermost decoder layers (pix2pix). Pair with loss=chen2019.
defaults:
  - schema
name: chen2019
depth: 8
base: 64
cap: 512
head: tanh
dropout: 0.5
dropout_layers: 3
resolution: [256, 256]
spots: 25
