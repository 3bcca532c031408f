# The same wall layout seen from ~1 m (the paper's close-range experiment, Sec. 3.2.1):
# at this range the spot is almost a point (README: "When is the point spot enough?").
defaults:
  - paper
camera:
  position: [0.7, 0.0, 1.0]
laser:
  position: [0.5, -0.2, 1.0]
