# nlos-render: the primary config. Every value is typed by the dataclasses in
# nlos_render/config/schema.py (units in their comments) and validated before anything is written.
defaults:
  - render_schema
  - scene: paper
  - target: units
  - noise: paper
  - transport: analytic
  - _self_

seed: 0          # one global seed; target and noise draw from derived streams (meta.json)
pictures: true   # write stack.png, stack_noisy.png, target.png

hydra:
  run:
    dir: outputs/render/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/render/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    validate:
      _target_: nlos_render.cli.render.ValidateConfig
