# nlos-train: the primary config. Groups: model, loss, optim, data, and experiment presets
# (experiment=units_cpu). Every value is typed (nlos_learn/config.py) and validated before
# anything is written.
defaults:
  - train_schema
  - model: unet_cpu
  - loss: paper
  - optim: paper
  - data: units_small
  - _self_
  - experiment: null

name: default
seed: 0

# The run directory is a function of the command line (less the execution keys: epochs,
# resume, threads, workers, ...), so the same command resumes the same run from
# checkpoints/last.pt, and `train.epochs=N` on the same command line continues it.
hydra:
  run:
    dir: outputs/train/${name}/${nlos_dirname:${hydra.job.override_dirname}}
  sweep:
    dir: multirun/train/${name}
    subdir: ${nlos_dirname:${hydra.job.override_dirname}}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys:
          - experiment
          - train.epochs
          - train.resume
          - train.threads
          - train.tensorboard
          - data.workers
          - data.basis_cache
          - progress
  callbacks:
    validate:
      _target_: nlos_learn.cli.train.ValidateTrain
