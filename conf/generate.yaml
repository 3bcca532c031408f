# nlos-generate: the primary config. The render groups (scene, target, noise, transport) as in
# render.yaml, plus a corpus preset. Every value is typed (nlos_render/corpus/config.py) and
# validated before anything is written.
defaults:
  - generate_schema
  - scene: paper
  - target: units
  - noise: paper
  - transport: analytic
  - corpus: units_paper
  - calibration: none
  - _self_

seed: 0  # one global seed; sample i draws from its own seed (manifest.json: seeds)

# The run directory is a function of the command line (less the execution keys), so running
# the same command again resumes the same corpus; a sweep puts one corpus per point under
# outputs/corpora/<name>/ and writes outputs/corpora/<name>/summary.json.
hydra:
  run:
    dir: outputs/corpora/${corpus.name}/${nlos_dirname:${hydra.job.override_dirname}}
  sweep:
    dir: outputs/corpora/${corpus.name}
    subdir: ${nlos_dirname:${hydra.job.override_dirname}}
  output_subdir: ${nlos_hydra_subdir:${corpus.job}}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys:
          - corpus
          - corpus.job
          - corpus.shards_per_job
          - corpus.verify
          - corpus.repair
          - corpus.basis_cache
          - transport.threads
          - render.threads
          - progress
  callbacks:
    validate:
      _target_: nlos_render.cli.generate.ValidateGenerate
    summary:
      _target_: nlos_render.cli.generate.SweepSummary
