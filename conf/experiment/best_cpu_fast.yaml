# @package _global_
# experiment=best_cpu at the stream's full pace: the same model, budget and scene, with the
# noise drawn by noise.sampler=fast (exact below 3 e-, Cornish-Fisher above: equal in
# distribution, tests/test_fast_sampler.py) and one background capture per corpus
# (noise.background_capture=once, the paper's Sec. 3.2.2: a fixed pattern in every stack,
# docs/corpora.md), and one torch thread beside the two loader workers on 2 cores (two threads
# there oversubscribe the cores: an epoch ran at 125 samples/s with 2, 227 with 1). The
# published best_cpu numbers were made with the defaults (exact, per_sample, 2 threads).
defaults:
  - best_cpu
name: best_cpu_fast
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
    - noise.sampler=fast
    - noise.background_capture=once
train:
  threads: 1
