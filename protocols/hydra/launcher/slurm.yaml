# Synthetic participants on a Slurm cluster through Hydra's submitit launcher, one job per
# participant, one CPU each (the runner keeps torch at one thread):
#   study run --multirun hydra/launcher=slurm study=S participant=P01,P02,...,P40 \
#       hydra.launcher.partition=YOUR_PARTITION
# Every job writes into the same study database (SQLite serialises the writers), so the study
# folder (storage.root) must be on a file system shared by the nodes with working POSIX locks;
# SQLite's write-ahead log does not work across the nodes of a network file system
# (docs/calibrate.md). Tested against a single-node cluster: tests/session/test_slurm_cluster.py.
defaults:
  - submitit_slurm

cpus_per_task: 1
tasks_per_node: 1
nodes: 1
mem_gb: 4
timeout_min: 180
partition: null
array_parallelism: 32
setup:
  - export OMP_NUM_THREADS=1
  - export MUJOCO_GL=egl
