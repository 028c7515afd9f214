"""Small builders shared by the tests."""

from __future__ import annotations

from pathlib import Path

import torch
from hydra import compose, initialize_config_module
from omegaconf import DictConfig
from tensordict import TensorDict

from torchrl_cvae import CVAE


def make_tiny_cvae(obs_dim: int = 3, act_dim: int = 2, **kwargs) -> CVAE:
    cells = dict(encoder_cells=(16, 16), prior_cells=(16, 16), decoder_cells=(16,))
    cells.update(kwargs)
    return CVAE(obs_dim, act_dim, **cells)


def make_tiny_model_env(termination_fn=None, world_model=None):
    """A tiny world-model env (obs 3, action 2 in [-1, 1]) and a deterministic policy on it: a
    ``CVAEWorldModel``, or a ``LearnedModelEnv`` around ``world_model`` when one is given."""
    from tensordict.nn import TensorDictModule
    from torchrl.data import Bounded, Unbounded

    from torchrl_cvae import CVAEWorldModel
    from torchrl_cvae.envs import LearnedModelEnv

    env_class = CVAEWorldModel if world_model is None else LearnedModelEnv
    env = env_class(
        make_tiny_cvae(3, 2) if world_model is None else world_model,
        observation_spec=Unbounded(shape=(3,)),
        action_spec=Bounded(-1.0, 1.0, shape=(2,)),
        termination_fn=termination_fn,
    )
    policy = TensorDictModule(
        lambda o: torch.tanh(o[..., :2]), in_keys=["observation"], out_keys=["action"]
    )
    return env, policy


def make_transitions(batch=(8,), obs_dim: int = 3, act_dim: int = 2) -> TensorDict:
    """Transitions of a fixed linear system s' = s + 0.1 * A a, r = s[0] - |a|² (plus small noise)."""
    batch = torch.Size(batch)
    gen = torch.Generator().manual_seed(1)
    mixing = torch.randn(act_dim, obs_dim, generator=gen)
    obs = torch.randn(*batch, obs_dim)
    act = torch.rand(*batch, act_dim) * 2 - 1
    next_obs = obs + 0.1 * act @ mixing + 0.01 * torch.randn(*batch, obs_dim)
    reward = obs[..., :1] - act.pow(2).sum(-1, keepdim=True)
    return TensorDict(
        observation=obs,
        action=act,
        next=TensorDict(observation=next_obs, reward=reward, batch_size=batch),
        batch_size=batch,
    )


def grads_of(module: torch.nn.Module) -> dict[str, bool]:
    """name -> whether the parameter received a non-zero gradient."""
    return {
        name: p.grad is not None and bool(p.grad.abs().sum() > 0)
        for name, p in module.named_parameters()
    }


def run_script(script: str, *args: str, timeout: float = 600, cwd: Path | None = None):
    """Run ``python sota_scripts/<script> *args`` (a ``*.py`` name) or ``python -m <script> *args``
    (a module) from the repository root, or from ``cwd``; the CompletedProcess."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    command = [str(root / "sota_scripts" / script)] if script.endswith(".py") else ["-m", script]
    return subprocess.run(
        [sys.executable, *command, *map(str, args)],
        cwd=root if cwd is None else cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def compose_run_config(*overrides: str) -> DictConfig:
    """The pipeline's Hydra config (``torchrl_cvae/pipeline/conf/cvae_mbpo.yaml``, composed from
    the installed package as a user would) with ``overrides``."""
    with initialize_config_module("torchrl_cvae.pipeline.conf", version_base="1.3"):
        return compose(config_name="cvae_mbpo", overrides=list(overrides))
