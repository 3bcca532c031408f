# @package _global_
# The paper's glyph corpus (Sec. 3.2): 0-9 and A H V X F L K Z, 30 augmented poses each
# (rotation, shift, height drawn per sample) = 540 targets on a 32x32-cell board; 18 test,
# the other 522 split 8:1 train/val.
defaults:
  - override /target: glyph
corpus:
  name: glyphs
  n: 540
  shard_size: 30
  dtype: float16
  split:
    test: 18
    train_val: [8, 1]
  augment:
    rotation: [-15.0, 15.0]
    shift: [-0.1, 0.1]
    height: [0.6, 0.85]
scene:
  target:
    cells: [32, 32]
