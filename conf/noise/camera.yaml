# Poisson-Gaussian noise at the camera's physical gain (aperture, exposure, QE, range):
# the SNR is whatever the scene gives.
defaults:
  - schema
snr_db: null
