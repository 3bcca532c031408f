# The spread a user's calibration of the scene leaves (issue 25), drawn per sample, uniform in
# [-s, s]: board distance +-1 cm, yaw and pitch +-1 deg, laser power +-5%, spot width +-20%.
# `nlos-generate calibration=user transport.orders=0` (or `data.generate=[...,
# calibration=user, transport.orders=0]` for a training stream; three bounces only) trains a
# learned model robust to it; nlos_render/corpus/calibration.py.
distance: 0.01
yaw: 1.0
pitch: 1.0
gain: 0.05
spot_width: 0.2
