# The paper's UNet (Sec. 2.2.2): 8 + 8 layers, 64 -> 512 channels, 25 spots at 256x256 px
# (75 input channels), sigmoid heads at 64, 128, 256 px. A GPU model: ~0.3 s per forward on
# 2 CPU threads (DESIGN.md), hours per epoch on CPU.
defaults:
  - schema
name: unet_paper
depth: 8
base: 64
cap: 512
head: sigmoid
dropout: 0.0
resolution: [256, 256]
spots: 25
