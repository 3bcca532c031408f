# @package _global_
# The attainable scene's protocol on 2 CPU cores (scene=attainable: the board 0.1 m from the
# wall; 5-20 of 8x8 units, 25 spots, 32 px stacks binned from the 256 px sensor, SNR 15.76 dB),
# streamed (fresh targets and noise every sample, 22 800 for training). The best decoder
# measured there needs no training: `nlos-eval run_dir=<this run> method=lattice` (the exact
# MAP of each stack, every test target recovered, ~38 FPS). What this preset trains is the best
# learned one, the SubspaceMLP (~12 min), for comparison (benchmarks/bench_decoders.py).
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
