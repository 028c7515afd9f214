# CVAE-MBPO (Algorithm 1 of the paper; method.md §4-5, §8). Every value is validated against
# the schema in sota_scripts/mbpo_config.py before any work starts.
defaults:
  - _self_
  - task: inverted_pendulum   # configs/task/*.yaml
  - algorithm: cvae_mbpo      # cvae_mbpo | cvae_no_adapt
  - model: cvae               # the world model and its training round
  - sac: default              # SAC agent and updates
  - rollout: default          # branched model rollouts and the model buffer
  - logger: csv               # csv | wandb
  - preset: paper             # paper (150-step episodes) | standard | smoke (preset last: it wins)
  - override hydra/job_logging: none     # the run writes its own files in run_dir, after
  - override hydra/hydra_logging: none   # validation; Hydra writes nothing

seed: 0
device: cpu                   # cpu | cuda | auto
total_frames: 7500            # real env steps of the run (about 8.5 minutes on 2 CPU cores)
frames_per_batch: 10          # env steps collected between two rounds of G updates each
num_collectors: 1             # >1: multi-process collection (MultiSyncCollector)
eval_every: 250               # env steps between evaluations (a multiple of frames_per_batch)
eval_episodes: 5              # complete deterministic episodes per evaluation
checkpoint_every_epochs: 4    # also at the end; 0 = only at the end
resume: false                 # continue the run found in run_dir
run_dir: runs/${task.name}/${algorithm.name}/seed${seed}
max_consecutive_nonfinite: 100  # non-finite SAC updates in a row before the run stops
max_nonfinite_env_steps: 100  # real transitions with NaN/inf (dropped, counted) before it stops
progress: true                # tqdm progress bar (false for sweeps)
compile: true                 # torch.compile the SAC loss (inductor; eager if compilation fails)

hydra:
  output_subdir: null         # the resolved config is saved as <run_dir>/config.yaml instead
  run:
    dir: .
  job:
    chdir: false
