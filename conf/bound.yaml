# nlos-bound: what a scene allows. The corpus groups of nlos-generate (scene, target, noise,
# transport, corpus) plus a `bound` node (typed by BoundConfig, nlos_learn/config.py).
#   nlos-bound                      # the paper protocol's default scene, every wall <-> board
#                                   # order (the default light): a search, not certified
#   nlos-bound transport.orders=0   # three bounces: the certified bound
#   nlos-bound scene=attainable     # the scene where Table 1 is attainable
#   nlos-bound -m scene.target.distance=0.1,0.2,0.3,0.5
defaults:
  - bound_schema
  - scene: paper
  - target: units
  - noise: paper
  - transport: analytic
  - corpus: units_paper
  - _self_

seed: 0

# The paper's protocol: 32 px stacks binned from the 256 px sensor (Table 1 runs on these).
scene:
  camera:
    resolution: [32, 32]
    binning: 8

hydra:
  run:
    dir: outputs/bound/${nlos_dirname:${hydra.job.override_dirname}}
  sweep:
    dir: outputs/bound/sweep
    subdir: ${nlos_dirname:${hydra.job.override_dirname}}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys:
          - progress
          - bound.out_dir
  callbacks:
    validate:
      _target_: nlos_learn.cli.bound.ValidateBound
    summary:
      _target_: nlos_learn.cli.bound.SweepSummary
