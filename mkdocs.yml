site_name: torchrl_cvae
site_description: Model-based RL with a conditional-VAE world model, as TorchRL components
docs_dir: docs
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - attr_list
  - pymdownx.superfences
# --strict turns every one of these warnings into a failed build.
validation:
  omitted_files: warn
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            members_order: source
            show_root_heading: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The world model in your code: world-model.md
  - The world models in your TorchRL pipeline: pipelines.md
  - Training: training.md
  - Sweeps: sweeps.md
  - Algorithms:
      - algorithms/index.md
      - cvae_mbpo: algorithms/cvae_mbpo.md
      - cvae_no_adapt: algorithms/cvae_no_adapt.md
      - mbpo: algorithms/mbpo.md
      - ampo: algorithms/ampo.md
      - sac: algorithms/sac.md
      - ddpg: algorithms/ddpg.md
  - Configuration:
      - config/index.md
      - task: config/task.md
      - model: config/model.md
      - adaptation: config/adaptation.md
      - policy: config/policy.md
      - rollout: config/rollout.md
      - gate: config/gate.md
      - logger: config/logger.md
      - preset: config/preset.md
  - Tasks: tasks.md
  - Method: method.md
  - Results:
      - results/index.md
      - (a) Convergence: results/claim-a.md
      - (c) Model adaptation: results/claim-c.md
      - (d) Latent features and value: results/claim-d.md
      - (e) Reaching the Reacher target: results/claim-e.md
      - Efficiency: results/efficiency.md
  - Benchmarks: benchmarks.md
  - Beyond the paper: beyond-the-paper.md
  - API reference:
      - torchrl_cvae.envs: api/envs.md
      - torchrl_cvae.modules: api/modules.md
      - torchrl_cvae.objectives: api/objectives.md
      - torchrl_cvae.data: api/data.md
      - torchrl_cvae.trainers: api/trainers.md
      - torchrl_cvae.evaluation: api/evaluation.md
      - torchrl_cvae.record: api/record.md
      - torchrl_cvae.utils: api/utils.md
      - torchrl_cvae.pipeline: api/pipeline.md
