# The paper's long-range scene with the board 0.1 m from the wall instead of 0.5 m (everything
# the paper fixes unchanged: 53.9 m range, 5x5 spots, 8x8 units, 256 px sensor, SNR 15.76 dB).
# nlos-bound finds no state more probable than the truth here (the MAP is the truth by
# hundreds to thousands of nats), where in the default scene 35-60% of targets have one:
# Table 1's numbers are physically attainable in this scene, though not yet by a sampler or
# decoder on 2 CPU cores (README, "What a scene allows").
defaults:
  - paper
target:
  distance: 0.1
