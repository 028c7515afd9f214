"""Tables and figures from run directories: aggregates with IQMs and intervals, learning curves,
the paper's figures, world-model calibration, and the index of experiments under ``results/``.

Each module is a command: ``python -m torchrl_cvae.analysis.<module> --help`` (or its
``torchrl-cvae-*`` console script). Needs the ``[analysis]`` extra.
"""
