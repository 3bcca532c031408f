# The Chen et al. 2019 steady-state NLOS UNet at the paper's size: tanh heads (rescaled to
# [0, 1]), dropout 0.5 on the three innermost decoder layers (pix2pix). Its own loss is
# loss=chen2019 (MSE only); a model option cannot override the loss group in Hydra, so pass it
# (experiment=unet_ss_cpu does, at CPU size). `nlos-train -m model=unet_paper,unet_ss,nlos_ot`
# compares the three rivals under one loss.
defaults:
  - schema
name: unet_ss
depth: 8
base: 64
cap: 512
head: tanh
dropout: 0.5
dropout_layers: 3
resolution: [256, 256]
spots: 25
