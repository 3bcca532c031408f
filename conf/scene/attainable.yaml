# The paper's long-range scene with the board 0.1 m from the wall instead of 0.5 m (everything
# the paper fixes unchanged: 53.9 m range, 5x5 spots, 8x8 units, 256 px sensor, SNR 15.76 dB).
# Here the exact Bayes MAP (nlos-bound, lattice engine) is the truth for every one of 400 test
# targets, certified, and the lattice decoder (nlos-eval method=lattice) recovers all of them
# from their noisy stacks at ~38 FPS on 2 CPU cores; in the default scene 60% of the targets
# have a state more probable than the truth (docs/reconstruction.md, "What a scene allows").
defaults:
  - paper
target:
  distance: 0.1
