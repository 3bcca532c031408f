# NLOS-OT at the CPU size of unet_cpu: 5 stride-2 convs (32 px -> a 128-value latent vector),
# 16 -> 128 channels; 3 autoencoder epochs, then the stack encoder. Input size and spot count
# from the data.
defaults:
  - schema
name: nlos_ot
depth: 5
base: 16
cap: 128
latent: 128
ae_epochs: 3
latent_weight: 1.0
