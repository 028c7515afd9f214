site_name: torchrl_cvae
docs_dir: docs
theme:
  name: material
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            members_order: source
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
nav:
  - Method: method.md
  - API reference:
      - envs: api/envs.md
      - modules: api/modules.md
      - objectives: api/objectives.md
      - data: api/data.md
      - trainers: api/trainers.md
      - evaluation: api/evaluation.md
      - record: api/record.md
      - utils: api/utils.md
