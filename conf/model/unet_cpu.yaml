# A CPU-sized UNet of the same design: 5 + 5 layers (32 px -> 1 px), 16 -> 128 channels,
# heads at 8, 16, 32 px; input size and spot count from the data.
defaults:
  - schema
name: unet_cpu
depth: 5
base: 16
cap: 128
head: sigmoid
dropout: 0.0
