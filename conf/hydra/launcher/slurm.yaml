# Slurm through submitit: one array task per job, e.g. one task per shard
#   nlos-generate -m corpus=units_paper 'corpus.job=range(0,157)' hydra/launcher=slurm
# Set partition / account for your cluster (hydra.launcher.partition=...). docs/corpora.md.
defaults:
  - submitit_slurm

timeout_min: 60
cpus_per_task: 2
tasks_per_node: 1
nodes: 1
mem_gb: 8
array_parallelism: 256   # at most this many shard tasks at once
partition: null
setup:
  - export OMP_NUM_THREADS=2
