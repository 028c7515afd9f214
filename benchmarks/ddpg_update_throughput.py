"""DDPG update throughput: DDPGUpdater against a hand-written PyTorch update. Not a test.

Hopper sizes (observation 11, action 3), actor and critic 2x256 ReLU, batch 256 of random
transitions. In one process, interleaved over repeats (median reported), after a warm-up:

    stock                 DDPGLoss + two Adams + SoftUpdate, the naive TorchRL loop
    updater               DDPGUpdater(compile=False)
    updater_compile       DDPGUpdater(compile=True)                  (torch.compile, inductor)
    hand_written          plain PyTorch DDPG update of the same networks (the eager reference)
    hand_written_compile  the same, its loss forward/backward compiled with the inductor options
                          of DDPGUpdater(compile=True) (the compiled reference)

Each variant counts updates/s; the ratios are to ``hand_written`` and ``hand_written_compile``.
Results and machine details go to a JSON file. Helpers shared with ``sac_update_throughput.py``
are in ``_update_bench.py``.

    python benchmarks/ddpg_update_throughput.py [--threads N] [--repeats 5] [--steps 50]
        [--cells 256 256] [--out benchmarks/results/ddpg_update_throughput.json]
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import torch
from _update_bench import add_compiled, common_args, measure_and_report, random_batches, with_params
from tensordict import TensorDict
from torch import nn
from torch.nn import functional as F
from torchrl.data import Bounded
from torchrl.objectives import DDPGLoss, SoftUpdate, ValueEstimators

from torchrl_cvae.modules import make_ddpg_actor, make_sac_qvalue
from torchrl_cvae.trainers import DDPGUpdater
from torchrl_cvae.trainers.compile_options import inductor_compile_kwargs

OBS, ACT, CELLS = 11, 3, (256, 256)


class HandWrittenDDPG:
    """Plain PyTorch DDPG step: target actor and critic, two Adams, soft targets.

    Same objective as ``DDPGLoss`` with a TD(0) estimator: ``y = r + gamma * (1 - terminated)
    * Q'(s', mu'(s'))``, the critic loss ``mean((Q(s, a) - y)^2)``, the actor loss
    ``-mean(Q(s, mu(s)))`` through detached critic weights; both from the pre-update parameters,
    summed and back-propagated once. With ``compile=True``, :meth:`losses` (and through
    AOTAutograd its backward) is compiled with the inductor options of
    ``DDPGUpdater(compile=True)``; the optimiser steps and the target update stay eager.
    """

    def __init__(
        self,
        policy: nn.Module,
        critic: nn.Module,
        low: torch.Tensor,
        high: torch.Tensor,
        *,
        gamma: float = 0.99,
        tau: float = 0.005,
        lr: float = 3e-4,
        compile: bool = False,
    ) -> None:
        self.policy, self.critic = policy, critic
        self.target_policy = copy.deepcopy(policy).requires_grad_(False)
        self.target_critic = copy.deepcopy(critic).requires_grad_(False)
        self.low, self.high = low, high
        self.gamma, self.tau = gamma, tau
        self.actor_optim = torch.optim.Adam(self.policy.parameters(), lr=lr)
        self.critic_optim = torch.optim.Adam(self.critic.parameters(), lr=lr)
        self._losses = self.losses
        if compile:
            self._losses = torch.compile(self.losses, **inductor_compile_kwargs({}))

    def act(self, policy: nn.Module, obs: torch.Tensor) -> torch.Tensor:
        # TanhModule's mapping of [-1, 1] onto [low, high]
        return self.low + (self.high - self.low) * (torch.tanh(policy(obs)) + 1) / 2

    def losses(
        self,
        obs: torch.Tensor,
        action: torch.Tensor,
        next_obs: torch.Tensor,
        reward: torch.Tensor,
        terminated: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        with torch.no_grad():
            next_action = self.act(self.target_policy, next_obs)
            next_q = self.target_critic(torch.cat([next_obs, next_action], -1)).squeeze(-1)
            target = reward.squeeze(-1) + self.gamma * (~terminated).squeeze(-1).float() * next_q
        loss_value = F.mse_loss(self.critic(torch.cat([obs, action], -1)).squeeze(-1), target)
        detached = {k: v.detach() for k, v in self.critic.named_parameters()}
        pi_in = torch.cat([obs, self.act(self.policy, obs)], -1)
        loss_actor = -torch.func.functional_call(self.critic, detached, (pi_in,)).mean()
        return loss_actor, loss_value

    def update(self, batch: TensorDict) -> dict[str, torch.Tensor]:
        loss_actor, loss_value = self._losses(
            batch["observation"],
            batch["action"],
            batch["next", "observation"],
            batch["next", "reward"],
            batch["next", "terminated"],
        )
        for optim in (self.actor_optim, self.critic_optim):
            optim.zero_grad(set_to_none=True)
        (loss_actor + loss_value).backward()
        for optim in (self.actor_optim, self.critic_optim):
            optim.step()
        with torch.no_grad():
            for online, target in (
                (self.policy, self.target_policy),
                (self.critic, self.target_critic),
            ):
                for target_p, p in zip(target.parameters(), online.parameters()):
                    target_p.lerp_(p, self.tau)
        return {"loss_actor": loss_actor.detach(), "loss_value": loss_value.detach()}


def hand_written_from(
    updater: DDPGUpdater,
    *,
    gamma: float = 0.99,
    tau: float = 0.005,
    lr: float = 3e-4,
    compile: bool = False,
) -> HandWrittenDDPG:
    """A :class:`HandWrittenDDPG` with exactly the parameters of ``updater`` (online and target)."""
    loss = updater.loss_module
    actor_template = loss.get_stateful_net("actor_network")
    critic_template = loss.get_stateful_net("value_network")

    def policy(params: TensorDict) -> nn.Module:
        return with_params(actor_template, params).module[0].module  # the MLP before TanhModule

    spec = updater.action_spec
    hand = HandWrittenDDPG(
        policy(loss.actor_network_params),
        with_params(critic_template, loss.value_network_params).module,
        spec.space.low,
        spec.space.high,
        gamma=gamma,
        tau=tau,
        lr=lr,
        compile=compile,
    )
    hand.target_policy = policy(loss.target_actor_network_params).requires_grad_(False)
    hand.target_critic = with_params(
        critic_template, loss.target_value_network_params
    ).module.requires_grad_(False)
    return hand


def stock_loop(seed: int, cells: tuple[int, ...] = CELLS) -> Callable[[TensorDict], object]:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    loss = DDPGLoss(
        make_ddpg_actor(OBS, spec, num_cells=cells),
        make_sac_qvalue(OBS, ACT, num_cells=cells),
        delay_actor=True,
        delay_value=True,
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
    target_updater = SoftUpdate(loss, tau=0.005)
    params = [
        [p for p in group.values(True, True) if p.requires_grad]
        for group in (loss.actor_network_params, loss.value_network_params)
    ]
    optims = [torch.optim.Adam(group, lr=3e-4) for group in params]

    def update(batch: TensorDict) -> TensorDict:
        out = loss(batch)
        (out["loss_actor"] + out["loss_value"]).backward()
        for optim in optims:
            optim.step()
            optim.zero_grad()
        target_updater.step()
        return out.detach()

    return update


def make_updater(seed: int, compile: bool | dict, cells: tuple[int, ...] = CELLS) -> DDPGUpdater:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    return DDPGUpdater(
        make_ddpg_actor(OBS, spec, num_cells=cells),
        make_sac_qvalue(OBS, ACT, num_cells=cells),
        action_spec=spec,
        compile=compile,
    )


def main() -> None:
    args = common_args(__doc__.splitlines()[0], "benchmarks/results/ddpg_update_throughput.json")
    cells = tuple(args.cells)
    batches = random_batches(8, args.batch_size, OBS, ACT)
    variants: dict[str, Callable] = {
        "stock": stock_loop(0, cells),
        "updater": make_updater(0, False, cells).update,
    }
    compile_info: dict[str, dict] = {}
    add_compiled(
        variants,
        compile_info,
        "updater_compile",
        lambda: make_updater(0, True, cells).update,
        batches,
    )
    variants["hand_written"] = hand_written_from(make_updater(0, False, cells)).update
    add_compiled(
        variants,
        compile_info,
        "hand_written_compile",
        lambda: hand_written_from(make_updater(0, False, cells), compile=True).update,
        batches,
    )
    config = {"observation_dim": OBS, "action_dim": ACT}
    measure_and_report("ddpg_update_throughput", args, config, variants, compile_info, batches)


if __name__ == "__main__":
    main()
