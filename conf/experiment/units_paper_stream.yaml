# @package _global_
# experiment=units_paper on the stream instead of the materialised corpus (33 GB): the same
# corpus config (corpus=units_paper: 10^4 targets, 25 x 256 x 256, its split), each sample
# composed in the loader's workers when it is drawn, nothing written. Made the fast way: the
# clean stack from the basis's rank-32 factors (corpus.factor_tol=1e-6, within 7e-7 of the
# basis peak per cell), the noise by noise.sampler=vector (fast's law by the vectorised
# float32 kernel), its Cornish-Fisher quantile from 1 e- up (noise.exact_below=1: at the
# camera's read noise of 2 e- within 8.3e-5 of the exact CDF everywhere), with one background
# capture per corpus (the paper's Sec. 3.2.2). Through the trainer's loader (2 workers,
# batch 4) it gives 50-90 samples/s on 2 cores, ~14 when the VM's memory is slow
# (benchmarks/results/stream.md, docs/corpora.md); the samples differ from the materialised
# corpus's bytes (other samplers), not in distribution.
defaults:
  - units_paper
  - override /data: units_small
name: units_paper_stream
data:
  generate:
    - corpus=units_paper
    # three bounces, the light its recorded numbers were made on (THREE_BOUNCE in
    # nlos_render/config/schema.py); without it, every wall <-> board order (the default)
    - transport.orders=0
    - noise.sampler=vector
    - noise.exact_below=1
    - noise.background_capture=once
    - corpus.factor_tol=1e-6
  workers: 2
