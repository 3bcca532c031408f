# Poisson-Gaussian noise with the gain calibrated to the paper's average SNR, 15.76 dB.
defaults:
  - schema
snr_db: 15.76
