# Model-based (and model-free) RL through one loop: docs/method.md. Every value lives in exactly one
# YAML file of this tree; torchrl_cvae/pipeline/config.py holds the types and checks, applied before
# any work starts.
defaults:
  - _self_
  - task: inverted_pendulum   # conf/task/*.yaml: the loop values of one task
  - model: cvae               # the world model and its training round (the algorithm picks it)
  - adaptation: mmd           # model adaptation (the algorithm picks it, or none)
  - policy: sac               # the policy learner (the algorithm picks it)
  - rollout: default          # branched model rollouts, the model buffer, real_ratio
  - gate: null               # macura | m2ac: rollouts gated per sample by the model's uncertainty
  - algorithm: cvae_mbpo      # cvae_mbpo | cvae_no_adapt | mbpo | ampo | sac | ddpg
  - optional overrides: ${algorithm}_${task}  # values of one (algorithm, task) pair
  - logger: csv               # csv | wandb
  - preset: paper             # paper (150-step episodes) | standard | smoke (preset last: it wins)
  - optional preset_model: ${preset}_${model}            # the preset's values of the parts
  - optional preset_adaptation: ${preset}_${adaptation}  # an algorithm may not have
  - optional preset_rollout: ${preset}_${rollout}
  - override hydra/job_logging: none     # the run writes its own files in run_dir, after
  - override hydra/hydra_logging: none   # validation; Hydra writes nothing

seed: 0
seeds: null                   # [0,1,2]: these seeds' runs stacked in one process, each in its own
                              #   run_dir (${seed} replaced by its seed) with a single run's files;
                              #   seed is then not used (docs: Training, Seeds in one process)
stack_updates: true           # with seeds: the policy updates of all seeds as one batched
                              #   computation where the learner has one (SAC); false: each seed's
                              #   in turn, bit for bit its single run's
device: cpu                   # cpu | cuda | auto
total_frames: 7500            # real env steps of the run (about 8.5 minutes on 2 CPU cores)
frames_per_batch: 10          # env steps collected between two rounds of G updates each
num_collectors: 1             # >1: multi-process collection (MultiSyncCollector)
eval_every: 250               # env steps between evaluations (a multiple of frames_per_batch)
eval_episodes: 5              # complete deterministic episodes per evaluation
checkpoint_every_epochs: 4    # also at the end; 0 = only at the end
keep_checkpoints_at: []       # env steps whose checkpoint is also kept, as checkpoint_<steps>.pt
                              #   (figures over training time: plot_reacher_trajectories.py)
resume: false                 # true: continue the run in run_dir; auto: resume it, skip it if it
                              #   finished, start it if absent (for re-launched sweeps)
run_dir: runs/${task.name}/${algorithm.name}/seed${seed}
variant: null                 # a name for a changed setting (e.g. k10 for longer branches): tables
                              #   and figures of aggregate.py label the run <algorithm>:<variant>
max_consecutive_nonfinite: 100  # non-finite policy updates in a row before the run stops
max_nonfinite_env_steps: 100  # real transitions with NaN/inf (dropped, counted) before it stops
progress: true                # tqdm progress bar (false for sweeps)
compile: true                 # torch.compile the policy loss (inductor; eager if compilation fails)
precision: fp32               # fp32 | bf16: the matmuls of model training, rollouts, adaptation
                              #   and policy updates in bfloat16 (docs: Training, Precision)
threads: null                 # torch threads; null: torch's default (all cores), but 1 per run
                              #   in a multirun (-m), whose runs share the cores (progress off too)

hydra:
  output_subdir: null         # the resolved config is saved as <run_dir>/config.yaml instead
  run:
    dir: .
  sweep:                      # a multirun's own files (multirun.yaml, submitit's logs); each
    dir: runs/sweeps/${now:%Y-%m-%d_%H-%M-%S}  # run writes to its run_dir as always
    subdir: ${hydra.job.num}
  callbacks:
    sweep_status:             # a multirun ends with the table of its runs (non-zero if one failed)
      _target_: torchrl_cvae.pipeline.sweep_status.SweepStatusCallback
  job:
    chdir: false
