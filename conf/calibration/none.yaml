# No calibration spread: every sample in the nominal scene (the default).
distance: 0.0
yaw: 0.0
pitch: 0.0
gain: 0.0
spot_width: 0.0
