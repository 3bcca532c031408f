# @package _global_
# A couple of minutes on 2 CPU cores: the CPU UNet on 512 unit targets at 32x32 px composed on
# the fly (the units_small corpus config with corpus.n=512), the paper's loss, a 20x larger lr.
defaults:
  - override /model: unet_cpu
  - override /optim: cpu
  - override /data: units_small
name: units_cpu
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
  epochs: 8
  batch_size: 4
  patience: 3
  threads: 2
