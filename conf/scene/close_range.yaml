# The same wall layout seen from ~1 m (the paper's close-range experiment, Sec. 3.2.1): the
# scanner faces the scan region and a wider occluder keeps the board hidden from the camera.
# At this range the spot is almost a point (docs/benchmarks.md: "When is the point spot enough?").
defaults:
  - paper
camera:
  position: [0.7, 0.0, 1.0]
laser:
  position: [-0.6, 0.0, 1.0]
occluder:
  center: [0.05, 0.0, 0.6]
  size: [0.7, 0.5]
