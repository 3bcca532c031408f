# @package _global_
# The attainable scene's protocol on 2 CPU cores (scene=attainable: the board 0.1 m from the
# wall; 5-20 of 8x8 units, 25 spots, 32 px stacks binned from the 256 px sensor, SNR 15.76 dB),
# streamed (fresh targets and noise every sample, 22 800 per epoch). What it trains is the best
# learned model measured there (benchmarks/bench_rivals.py): the paper's UNet at CPU size with
# the lmmse physics front (the stack standardised per pixel plus its linear-MMSE estimate of f
# as one more channel), 8 epochs (182 400 samples, ~40 min alone: test SSIM 0.630, against
# 0.525 after 2 epochs; benchmarks/results/budget.md). The best decoder needs no training:
# `nlos-eval run_dir=<this run> method=lattice` (the exact MAP of each stack, every test target
# recovered, ~38 FPS). `model.hidden` / `layers` size the SubspaceMLP of `model=subspace_mlp`.
defaults:
  - override /model: unet_lmmse_cpu
  - override /optim: cpu
  - override /data: units_small
name: best_cpu
model:
  hidden: 1024
  layers: 3
data:
  generate:
    - corpus=units_paper
    # three bounces, the light its recorded numbers were made on (THREE_BOUNCE in
    # nlos_render/config/schema.py); without it, every wall <-> board order (the default)
    - transport.orders=0
    - scene=attainable
    - corpus.n=24000
    - corpus.split.test=400
    - corpus.split.train_val=[19,1]
    - scene.camera.resolution=[32,32]
    - scene.camera.binning=8
    # the noise and composition its recorded numbers were measured with (REFERENCE_SETTINGS
    # in nlos_render/config/schema.py; the defaults are faster: docs/corpora.md)
    - noise.sampler=exact
    - noise.exact_below=3
    - noise.background_capture=per_sample
    - corpus.factor_tol=null
    - transport.pixel_order=1  # a binned pixel's centre (the default now follows binning)
  workers: 2
  limit_val: 400
train:
  epochs: 8
  batch_size: 32
  patience: 0
  threads: 2
