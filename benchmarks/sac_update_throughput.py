"""SAC update throughput: TorchRL pipeline variants against a hand-written PyTorch update. Not a test.

Hopper sizes (observation 11, action 3), actor and twin critics 2x256 ReLU, batch 256 of random
transitions. In one process, interleaved over repeats (median reported), after a warm-up:

    stock            SACLoss + three Adams + SoftUpdate, the naive TorchRL loop
    updater          SACUpdater(compile=False)
    updater_compile  SACUpdater(compile=True)                      (torch.compile, inductor)
    updater_mincut   the same with inductor's default min-cut partitioner (saves bool ReLU masks)
    updater_aot      SACUpdater(compile={"backend": "aot_eager"})  (torch.compile, no codegen)
    hand_written     plain PyTorch SAC update of the same networks (the eager reference)
    hand_written_compile  the same, its loss forward/backward compiled with the inductor options
                     of SACUpdater(compile=True) (the compiled reference)

Each variant counts updates/s; the ratios are to ``hand_written`` and ``hand_written_compile``.
Results and machine details go to a JSON file (written to a temporary file, then renamed). The
helpers shared with ``ddpg_update_throughput.py`` are in ``_update_bench.py``.

    python benchmarks/sac_update_throughput.py [--threads N] [--repeats 5] [--steps 50]
        [--cells 256 256] [--out benchmarks/results/sac_update_throughput.json]
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable

import torch
from _update_bench import add_compiled, common_args, measure_and_report, random_batches, with_params
from tensordict import TensorDict
from torch import nn
from torch.nn import functional as F
from torchrl.data import Bounded
from torchrl.objectives import SACLoss, SoftUpdate, ValueEstimators

from torchrl_cvae.modules.sac_networks import make_sac_actor, make_sac_qvalue
from torchrl_cvae.trainers.compile_options import inductor_compile_kwargs
from torchrl_cvae.trainers.sac_updater import SACUpdater

OBS, ACT, CELLS = 11, 3, (256, 256)
# scale = softplus(x + b) + 0.01 with softplus(b) = 0.99 (scale(0) == 1), clamped at 1e-4: the same
# mapping as NormalParamExtractor("biased_softplus_1.0", scale_lb=1e-4) in make_sac_actor.
_SCALE_MIN, _SCALE_LB = 0.01, 1e-4
_SOFTPLUS_BIAS = math.log(math.expm1(1.0 - _SCALE_MIN))


class HandWrittenSAC:
    """Plain PyTorch SAC step: twin Q, auto-entropy, soft targets, Adam; no TensorDict modules.

    Same objective as ``SACLoss`` v2: the three losses are computed from the pre-update
    parameters, summed and back-propagated once; the actor loss reads the critics through
    detached weights. Noise is drawn in SACLoss' order (next-state actions first), so with the
    same seed the two give the same numbers. With ``compile=True``, :meth:`losses` (and through
    AOTAutograd its backward) is compiled with the inductor options of ``SACUpdater(compile=True)``;
    the optimiser steps and the target update stay eager, as in the updater.
    """

    def __init__(
        self,
        policy: nn.Module,
        q1: nn.Module,
        q2: nn.Module,
        *,
        log_alpha: float = 0.0,
        target_entropy: float = -float(ACT),
        gamma: float = 0.99,
        tau: float = 0.005,
        lr: float = 3e-4,
        compile: bool = False,
    ) -> None:
        self.policy, self.critics = policy, nn.ModuleList([q1, q2])
        self.targets = copy.deepcopy(self.critics).requires_grad_(False)
        self.log_alpha = torch.tensor(float(log_alpha), requires_grad=True)
        self.target_entropy, self.gamma, self.tau = target_entropy, gamma, tau
        self.actor_optim = torch.optim.Adam(self.policy.parameters(), lr=lr)
        self.critic_optim = torch.optim.Adam(self.critics.parameters(), lr=lr)
        self.alpha_optim = torch.optim.Adam([self.log_alpha], lr=lr)
        self._losses = self.losses
        if compile:
            self._losses = torch.compile(self.losses, **inductor_compile_kwargs({}))

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc, raw_scale = self.policy(obs).chunk(2, -1)
        scale = (F.softplus(raw_scale + _SOFTPLUS_BIAS) + _SCALE_MIN).clamp_min(_SCALE_LB)
        pre_tanh = loc + scale * torch.randn_like(loc)
        normal_lp = (
            -0.5 * ((pre_tanh - loc) / scale) ** 2 - scale.log() - 0.5 * math.log(2 * math.pi)
        )
        log_det = 2.0 * (math.log(2.0) - pre_tanh - F.softplus(-2.0 * pre_tanh))  # log|d tanh|
        return torch.tanh(pre_tanh), (normal_lp - log_det).sum(-1)

    def losses(
        self,
        obs: torch.Tensor,
        action: torch.Tensor,
        next_obs: torch.Tensor,
        reward: torch.Tensor,
        terminated: torch.Tensor,
    ) -> tuple[torch.Tensor, ...]:
        reward = reward.squeeze(-1)
        not_terminated = (~terminated).squeeze(-1).float()
        alpha = self.log_alpha.detach().exp()
        with torch.no_grad():
            next_action, next_lp = self.sample(next_obs)
            next_in = torch.cat([next_obs, next_action], -1)
            next_q = torch.min(self.targets[0](next_in), self.targets[1](next_in)).squeeze(-1)
            target = reward + self.gamma * not_terminated * (next_q - alpha * next_lp)
        q_in = torch.cat([obs, action], -1)
        loss_q = sum(F.mse_loss(q(q_in).squeeze(-1), target) for q in self.critics)
        new_action, log_prob = self.sample(obs)
        pi_in = torch.cat([obs, new_action], -1)
        q_pi = torch.min(
            *[
                torch.func.functional_call(
                    q, {k: v.detach() for k, v in q.named_parameters()}, (pi_in,)
                )
                for q in self.critics
            ]
        ).squeeze(-1)
        loss_actor = (alpha * log_prob - q_pi).mean()
        loss_alpha = -(self.log_alpha * (log_prob.detach() + self.target_entropy)).mean()
        return loss_q, loss_actor, loss_alpha, alpha

    def update(self, batch: TensorDict) -> dict[str, torch.Tensor]:
        loss_q, loss_actor, loss_alpha, alpha = self._losses(
            batch["observation"],
            batch["action"],
            batch["next", "observation"],
            batch["next", "reward"],
            batch["next", "terminated"],
        )
        for optim in (self.actor_optim, self.critic_optim, self.alpha_optim):
            optim.zero_grad(set_to_none=True)
        (loss_q + loss_actor + loss_alpha).backward()
        for optim in (self.actor_optim, self.critic_optim, self.alpha_optim):
            optim.step()
        with torch.no_grad():
            for target_p, p in zip(self.targets.parameters(), self.critics.parameters()):
                target_p.lerp_(p, self.tau)
        return {
            "loss_actor": loss_actor.detach(),
            "loss_qvalue": loss_q.detach(),
            "loss_alpha": loss_alpha.detach(),
            "alpha": alpha,
        }


def hand_written_from(
    updater: SACUpdater,
    *,
    gamma: float = 0.99,
    tau: float = 0.005,
    lr: float = 3e-4,
    compile: bool = False,
) -> HandWrittenSAC:
    """A :class:`HandWrittenSAC` with exactly the parameters of ``updater`` (online and target)."""
    loss = updater.loss_module
    actor = with_params(loss.get_stateful_net("actor_network"), loss.actor_network_params)
    policy = actor.module[0].module[0]  # the MLP in front of NormalParamExtractor
    template = loss.get_stateful_net("qvalue_network")
    q1, q2 = (with_params(template, loss.qvalue_network_params[i]).module for i in range(2))
    hand = HandWrittenSAC(
        policy,
        q1,
        q2,
        log_alpha=loss.log_alpha.item(),
        gamma=gamma,
        tau=tau,
        lr=lr,
        target_entropy=loss.target_entropy.item(),
        compile=compile,
    )
    targets = [with_params(template, loss.target_qvalue_network_params[i]).module for i in range(2)]
    hand.targets = nn.ModuleList(targets).requires_grad_(False)
    return hand


def stock_loop(seed: int, cells: tuple[int, ...] = CELLS) -> Callable[[TensorDict], object]:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    loss = SACLoss(
        make_sac_actor(OBS, spec, num_cells=cells),
        make_sac_qvalue(OBS, ACT, num_cells=cells),
        num_qvalue_nets=2,
        loss_function="l2",
        delay_qvalue=True,
        action_spec=spec,
    )
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.99)
    target_updater = SoftUpdate(loss, tau=0.005)
    optims = [
        torch.optim.Adam(loss.actor_network_params.flatten_keys().values(), lr=3e-4),
        torch.optim.Adam(loss.qvalue_network_params.flatten_keys().values(), lr=3e-4),
        torch.optim.Adam([loss.log_alpha], lr=3e-4),
    ]

    def update(batch: TensorDict) -> TensorDict:
        out = loss(batch)
        (out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]).backward()
        for optim in optims:
            optim.step()
            optim.zero_grad()
        target_updater.step()
        return out.detach()

    return update


def make_updater(seed: int, compile: bool | dict, cells: tuple[int, ...] = CELLS) -> SACUpdater:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    return SACUpdater(
        make_sac_actor(OBS, spec, num_cells=cells),
        make_sac_qvalue(OBS, ACT, num_cells=cells),
        action_spec=spec,
        compile=compile,
    )


def main() -> None:
    args = common_args(__doc__.splitlines()[0], "benchmarks/results/sac_update_throughput.json")
    cells = tuple(args.cells)
    batches = random_batches(8, args.batch_size, OBS, ACT)

    variants: dict[str, Callable] = {
        "stock": stock_loop(0, cells),
        "updater": make_updater(0, False, cells).update,
    }
    compile_info: dict[str, dict] = {}
    compiled_variants = (
        ("updater_compile", True),
        ("updater_mincut", {"options": {"custom_partitioner_fn": None, "fallback_random": True}}),
        ("updater_aot", {"backend": "aot_eager"}),
    )
    for name, option in compiled_variants:
        add_compiled(
            variants,
            compile_info,
            name,
            lambda option=option: make_updater(0, option, cells).update,
            batches,
        )
    torch.manual_seed(0)
    variants["hand_written"] = hand_written_from(make_updater(0, False, cells)).update
    add_compiled(
        variants,
        compile_info,
        "hand_written_compile",
        lambda: hand_written_from(make_updater(0, False, cells), compile=True).update,
        batches,
    )
    config = {"observation_dim": OBS, "action_dim": ACT}
    measure_and_report("sac_update_throughput", args, config, variants, compile_info, batches)


if __name__ == "__main__":
    main()
