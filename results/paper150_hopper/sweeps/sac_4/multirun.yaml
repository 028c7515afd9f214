hydra:
  run:
    dir: .
  sweep:
    dir: results/paper150_hopper/sweeps/sac_4
    subdir: ${hydra.job.num}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: 1
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    root: null
    disable_existing_loggers: false
  job_logging:
    version: 1
    root: null
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks:
    sweep_status:
      _target_: sweep_status.SweepStatusCallback
  output_subdir: null
  overrides:
    hydra:
    - hydra/launcher=local
    - hydra.launcher.n_jobs=1
    - hydra.sweep.dir=results/paper150_hopper/sweeps/sac_4
    - hydra.mode=MULTIRUN
    task:
    - task=hopper
    - algorithm=sac
    - seed=4
    - total_frames=30000
    - checkpoint_every_epochs=1
    - resume=auto
    - run_dir=results/paper150_hopper/runs/${algorithm.name}/seed${seed}
  job:
    name: cvae_mbpo
    chdir: false
    override_dirname: algorithm=sac,checkpoint_every_epochs=1,resume=auto,run_dir=results/paper150_hopper/runs/${algorithm.name}/seed${seed},seed=4,task=hopper,total_frames=30000
    id: ???
    num: ???
    config_name: cvae_mbpo
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: .
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: configs
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      preset: paper
      logger: csv
      algorithm: sac
      gate: null
      rollout: null
      policy: sac
      adaptation: null
      model: null
      task: hopper
      preset_rollout: paper_None
      preset_adaptation: paper_None
      preset_model: paper_None
      overrides: sac_hopper
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: none
      hydra/hydra_logging: none
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: local
      hydra/output: default
  verbose: false
seed: 4
device: cpu
total_frames: 30000
frames_per_batch: 10
num_collectors: 1
eval_every: 250
eval_episodes: 5
checkpoint_every_epochs: 1
keep_checkpoints_at: []
resume: auto
run_dir: results/paper150_hopper/runs/${algorithm.name}/seed${seed}
variant: null
max_consecutive_nonfinite: 100
max_nonfinite_env_steps: 100
progress: true
compile: true
threads: null
task:
  name: hopper
  max_episode_steps: 150
  target_entropy: -1.0
  utd_ratio: 20
  model_free_utd_ratio: 1
  init_random_frames: 5000
  epoch_length: 1000
  model_train_freq: 250
  rollout_schedule:
  - 20
  - 150
  - 1
  - 15
policy:
  name: sac
  num_cells:
  - 256
  - 256
  lr: 0.0003
  gamma: 0.99
  tau: 0.005
  batch_size: 256
  alpha_init: 1.0
algorithm:
  name: sac
logger:
  backend: csv
  project: torchrl_cvae
  mode: offline
