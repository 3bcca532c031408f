# @package _global_
# experiment=best_cpu in the default (paper) scene: the same model and budget, for the
# default-scene rows beside the Bayes reference.
defaults:
  - best_cpu
name: best_cpu_paper
data:
  generate:
    - corpus=units_paper
    # three bounces, the light its recorded numbers were made on (THREE_BOUNCE in
    # nlos_render/config/schema.py); without it, every wall <-> board order (the default)
    - transport.orders=0
    - scene=paper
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
