# @package _global_
# The best decoder measured in the attainable scene (scene=attainable: the board 0.1 m from
# the wall) on 2 CPU cores: the SubspaceMLP trained on a stream of fresh protocol samples
# (5-20 of 8x8 units, 25 spots, 32 px stacks binned from the 256 px sensor, SNR 15.76 dB),
# scored with `nlos-eval ... refine=search` (its output refined by local search on each
# stack's posterior). ~15 min of training.
defaults:
  - override /model: subspace_mlp
  - override /optim: cpu
  - override /data: units_small
name: best_cpu
model:
  hidden: 1024
  layers: 3
data:
  generate:
    - corpus=units_paper
    - scene=attainable
    - corpus.n=24000
    - corpus.split.test=400
    - corpus.split.train_val=[19,1]
    - scene.camera.resolution=[32,32]
    - scene.camera.binning=8
  workers: 2
  limit_val: 400
train:
  epochs: 4
  batch_size: 32
  patience: 0
  threads: 2
