# One SLURM job per run, through Hydra's submitit launcher (hydra-submitit-launcher):
# `torchrl-cvae-train -m hydra/launcher=slurm hydra.launcher.partition=<yours> ...`.
# The values below fit the paper preset's runs on 1 core; change them on the command line.
# `hydra/launcher=submitit_local` runs the same jobs as local processes (what the tests use).
defaults:
  - submitit_slurm
timeout_min: 240          # per run; a run cut off by it resumes with resume=auto
max_num_timeout: 3        # a job at its time limit is requeued (submitit) this many times, and
                          #   with resume=auto continues from its last checkpoint
cpus_per_task: 1          # matches threads=1, which a multirun sets
mem_gb: 8
tasks_per_node: 1
array_parallelism: 64     # runs of the array at the same time
partition: null           # your cluster's partition
setup: []                 # shell lines before each run, e.g. ["source .venv/bin/activate"]
