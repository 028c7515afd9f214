"""The training pipeline: the MBPO-style loop, its recipes, config, run directories and sweeps.

This is the only part of the package that reads a (Hydra) config; it builds the library's
parts through the registries of :mod:`~torchrl_cvae.pipeline.recipes`. It needs the
``[pipeline]`` extra (``pip install "torchrl_cvae[pipeline]"``). The command line is
``torchrl-cvae-train`` (or ``python -m torchrl_cvae.pipeline``, or
``python sota_scripts/cvae_mbpo.py``), with the configs of ``torchrl_cvae/pipeline/conf``; in
Python, :func:`torchrl_cvae.pipeline.train.train` runs a validated config.

Example:
    >>> from hydra import compose, initialize_config_module
    >>> from torchrl_cvae.pipeline import validate
    >>> with initialize_config_module("torchrl_cvae.pipeline.conf", version_base="1.3"):
    ...     cfg = compose("cvae_mbpo", overrides=["preset=smoke", "algorithm=mbpo"])
    >>> validate(cfg).model.name
    'ensemble'
"""

from torchrl_cvae.pipeline.config import ConfigError, algorithm_names, validate
from torchrl_cvae.pipeline.recipes import Recipe, make_recipe
from torchrl_cvae.pipeline.registry import Part, Registry
from torchrl_cvae.pipeline.run_dir import RunError

__all__ = [
    "ConfigError",
    "Part",
    "Recipe",
    "Registry",
    "RunError",
    "algorithm_names",
    "make_recipe",
    "validate",
]
