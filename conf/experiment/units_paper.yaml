# @package _global_
# The paper's training (GPU): the paper UNet on the materialised units_paper corpus, batch 4,
# Adam 5e-5 / (1 + epoch / 3), early stopping on val SSIM.
defaults:
  - override /model: unet_paper
  - override /optim: paper
  - override /data: units_paper
name: units_paper
train:
  epochs: 50
  batch_size: 4
  patience: 5
  device: cuda
