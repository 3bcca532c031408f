# NLOS-OT (Geng et al., IEEE TIP 2022) at the paper's size: a target autoencoder (8 stride-2
# convs, 64 -> 512 channels, a 512-value latent vector at 1x1, 8 transposed convs, sigmoid heads
# at 64/128/256 px) trained for ae_epochs on the targets alone, then frozen while a stack encoder
# of the same shape learns to reach its latent (nlos_learn/models/nlos_ot.py, nlos_learn/train.py).
defaults:
  - schema
name: nlos_ot
depth: 8
base: 64
cap: 512
latent: 512
ae_epochs: 10
latent_weight: 1.0
resolution: [256, 256]
spots: 25
