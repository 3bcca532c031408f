# The Chen et al. 2019 steady-state UNet at the CPU size of unet_cpu: 5 + 5 layers, 16 -> 128
# channels, tanh heads (rescaled to [0, 1]), dropout 0.5 on the three innermost decoder layers;
# input size and spot count from the data. Pair with loss=chen2019 (experiment=unet_ss_cpu does).
defaults:
  - schema
name: unet_ss_cpu
depth: 5
base: 16
cap: 128
head: tanh
dropout: 0.5
dropout_layers: 3
