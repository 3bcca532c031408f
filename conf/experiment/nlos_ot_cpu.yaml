# @package _global_
# units_cpu with NLOS-OT (CPU size): 3 autoencoder epochs on the targets, then 7 epochs of the
# stack encoder (early stopping counts only those), the paper's loss, the CPU lr.
defaults:
  - override /model: nlos_ot_cpu
  - override /optim: cpu
  - override /data: units_small
name: nlos_ot_cpu
data:
  generate:
    - corpus=units_small
    # three bounces, the light its recorded numbers were made on (THREE_BOUNCE in
    # nlos_render/config/schema.py); without it, every wall <-> board order (the default)
    - transport.orders=0
    - corpus.n=512
    - corpus.split.test=32
    # the noise and composition its recorded numbers were measured with (REFERENCE_SETTINGS
    # in nlos_render/config/schema.py; the defaults are faster: docs/corpora.md)
    - noise.sampler=exact
    - noise.exact_below=3
    - noise.background_capture=per_sample
    - corpus.factor_tol=null
    - transport.pixel_order=1  # a binned pixel's centre (the default now follows binning)
train:
  epochs: 10
  batch_size: 4
  patience: 3
  threads: 2
