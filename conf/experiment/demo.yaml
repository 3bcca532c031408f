# @package _global_
# make demo's training step (~2 min on 2 cores): the SubspaceMLP on 1024 unit targets under the
# paper's protocol at CPU size (5-20 of 8x8 units, 25 spots, SNR 15.76 dB on the 256 px sensor
# read out 8x8-binned into 32 px stacks) in the attainable scene (board 0.1 m from the wall),
# composed on the fly from the cached basis.
defaults:
  - override /model: subspace_mlp
  - override /optim: cpu
  - override /data: units_small
name: demo
data:
  generate:
    - corpus=units_paper
    - scene=attainable
    - corpus.n=1024
    - corpus.split.test=64
    - scene.camera.resolution=[32,32]
    - scene.camera.binning=8
    # the noise and composition its recorded numbers were measured with (REFERENCE_SETTINGS
    # in nlos_render/config/schema.py; the defaults are faster: docs/corpora.md)
    - noise.sampler=exact
    - noise.exact_below=3
    - noise.background_capture=per_sample
    - corpus.factor_tol=null
    - transport.pixel_order=1  # a binned pixel's centre (the default now follows binning)
train:
  epochs: 8
  batch_size: 8
  patience: 0  # val SSIM is too noisy on 64 val targets to stop on
  threads: 2
