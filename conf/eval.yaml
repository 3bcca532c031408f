# nlos-eval: a trained run (method=model) or a numerical baseline (method=tikhonov|tsvd|fista|fista_tv|jvc)
# on a split of the run's data. Typed by EvalConfig (nlos_learn/config.py).
#   nlos-eval run_dir=outputs/train/units_cpu/default
#   nlos-eval run_dir=outputs/train/units_cpu/default method=fista
defaults:
  - eval_schema
  - _self_

hydra:
  run:
    dir: ${run_dir}/eval  # Hydra's log only; outputs go to out_dir (default <run_dir>/eval/<split>-<method>)
  output_subdir: null
  job:
    chdir: false
  callbacks:
    validate:
      _target_: nlos_learn.cli.eval.ValidateEval
