"""A finished (or checkpointed) run, rebuilt for analysis: its config, parts, data and critic.

Used by the figure scripts (``plot_latent_tsne.py``, ``plot_reacher_trajectories.py``)::

    run = load_trained_run("results/paper150/inverted_pendulum/cvae_mbpo/seed0")
    values = state_values(run, run.real["observation"])
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchrl_cvae.pipeline.recipes import Recipe, make_recipe
from torchrl_cvae.pipeline.config import validate
from torchrl_cvae.pipeline.factories import make_env
from omegaconf import DictConfig
from torchrl_cvae.pipeline.run_dir import RunFiles, load_run_checkpoint, load_saved_config
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


@dataclass
class TrainedRun:
    cfg: DictConfig
    env: EnvBase
    recipe: Recipe
    real: TensorDictBase  # every real transition of the run (its real buffer)
    model: TensorDictBase | None  # the model buffer's simulated transitions (None: model-free)
    env_steps: int  # env steps of the checkpoint


def load_trained_run(run_dir: str, checkpoint: str | None = None) -> TrainedRun:
    """The run in ``run_dir`` at ``checkpoint`` (default: its latest ``checkpoint.pt``), on CPU."""
    files = RunFiles(run_dir)
    cfg = validate(load_saved_config(files.config))
    cfg.compile = False  # nothing is trained here
    device = torch.device("cpu")
    env = make_env(cfg, cfg.seed, device)
    recipe = make_recipe(cfg, env, device)
    state = load_run_checkpoint(checkpoint or files.checkpoint)
    for name, part in recipe.stateful_parts().items():
        part.load_state_dict(state["parts"][name])
    model = state["model_rb"]["data"] if state.get("model_rb") else None
    return TrainedRun(cfg, env, recipe, state["real_rb"]["data"], model, state["loop"]["env_steps"])


@torch.no_grad()
def state_values(run: TrainedRun, observation: torch.Tensor) -> torch.Tensor:
    """V(s) = min over the critics of Q(s, a) at the policy's deterministic action a."""
    td = TensorDict(observation=observation, batch_size=observation.shape[:-1])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        run.recipe.policy(td)
    loss = run.recipe.updater.loss_module
    if hasattr(loss, "qvalue_network_params"):  # SACLoss: the twin critics, stacked
        network, params = loss.qvalue_network, loss.qvalue_network_params
    else:  # DDPGLoss: one critic
        network, params = loss.value_network, loss.value_network_params.unsqueeze(0)
    values = []
    for i in range(params.shape[0]):
        with params[i].to_module(network):
            values.append(network(td.clone())["state_action_value"].squeeze(-1))
    return torch.stack(values).min(0).values
