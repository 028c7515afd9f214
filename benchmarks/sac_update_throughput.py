"""SAC update throughput: TorchRL pipeline variants against a hand-written PyTorch update. Not a test.

Hopper sizes (observation 11, action 3), actor and twin critics 2x256 ReLU, batch 256 of random
transitions. In one process, interleaved over repeats (median reported), after a warm-up:

    stock            SACLoss + three Adams + SoftUpdate, the naive TorchRL loop
    updater          SACUpdater(compile=False)
    updater_compile  SACUpdater(compile=True)                      (torch.compile, inductor)
    updater_mincut   the same with inductor's default min-cut partitioner (saves bool ReLU masks)
    updater_aot      SACUpdater(compile={"backend": "aot_eager"})  (torch.compile, no codegen)
    hand_written     plain PyTorch SAC update of the same networks (the reference, ratio 1.0)

Each variant counts updates/s; the ratio is to ``hand_written``. Results and machine details go to
a JSON file (written to a temporary file, then renamed).

    python benchmarks/sac_update_throughput.py [--threads N] [--repeats 5] [--steps 50]
        [--out benchmarks/results/sac_update_throughput.json]
"""

from __future__ import annotations

import argparse
import copy
import math
import statistics
import time
import traceback
from collections.abc import Callable

import torch
from _report import machine_info, write_json
from tensordict import TensorDict
from torch import nn
from torch.nn import functional as F
from torchrl.data import Bounded
from torchrl.objectives import SACLoss, SoftUpdate, ValueEstimators

from torchrl_cvae.modules.sac_networks import make_sac_actor, make_sac_qvalue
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
    same seed the two give the same numbers.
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
    ) -> None:
        self.policy, self.critics = policy, nn.ModuleList([q1, q2])
        self.targets = copy.deepcopy(self.critics).requires_grad_(False)
        self.log_alpha = torch.tensor(float(log_alpha), requires_grad=True)
        self.target_entropy, self.gamma, self.tau = target_entropy, gamma, tau
        self.actor_optim = torch.optim.Adam(self.policy.parameters(), lr=lr)
        self.critic_optim = torch.optim.Adam(self.critics.parameters(), lr=lr)
        self.alpha_optim = torch.optim.Adam([self.log_alpha], lr=lr)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        loc, raw_scale = self.policy(obs).chunk(2, -1)
        scale = (F.softplus(raw_scale + _SOFTPLUS_BIAS) + _SCALE_MIN).clamp_min(_SCALE_LB)
        pre_tanh = loc + scale * torch.randn_like(loc)
        normal_lp = (
            -0.5 * ((pre_tanh - loc) / scale) ** 2 - scale.log() - 0.5 * math.log(2 * math.pi)
        )
        log_det = 2.0 * (math.log(2.0) - pre_tanh - F.softplus(-2.0 * pre_tanh))  # log|d tanh|
        return torch.tanh(pre_tanh), (normal_lp - log_det).sum(-1)

    def update(self, batch: TensorDict) -> dict[str, torch.Tensor]:
        obs, action = batch["observation"], batch["action"]
        next_obs = batch["next", "observation"]
        reward = batch["next", "reward"].squeeze(-1)
        not_terminated = (~batch["next", "terminated"]).squeeze(-1).float()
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


def _with_params(module: nn.Module, params: TensorDict) -> nn.Module:
    """A copy of ``module`` whose parameters are fresh clones of ``params`` (keys = module paths)."""
    module = copy.deepcopy(module)
    for key, value in params.items(True, True):
        owner = module.get_submodule(".".join(key[:-1]))
        setattr(owner, key[-1], nn.Parameter(value.detach().clone()))
    return module


def hand_written_from(
    updater: SACUpdater, *, gamma: float = 0.99, tau: float = 0.005, lr: float = 3e-4
) -> HandWrittenSAC:
    """A :class:`HandWrittenSAC` with exactly the parameters of ``updater`` (online and target)."""
    loss = updater.loss_module
    actor = _with_params(loss.get_stateful_net("actor_network"), loss.actor_network_params)
    policy = actor.module[0].module[0]  # the MLP in front of NormalParamExtractor
    template = loss.get_stateful_net("qvalue_network")
    q1, q2 = (_with_params(template, loss.qvalue_network_params[i]).module for i in range(2))
    hand = HandWrittenSAC(
        policy,
        q1,
        q2,
        log_alpha=loss.log_alpha.item(),
        gamma=gamma,
        tau=tau,
        lr=lr,
        target_entropy=loss.target_entropy.item(),
    )
    targets = [
        _with_params(template, loss.target_qvalue_network_params[i]).module for i in range(2)
    ]
    hand.targets = nn.ModuleList(targets).requires_grad_(False)
    return hand


def stock_loop(seed: int) -> Callable[[TensorDict], object]:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    loss = SACLoss(
        make_sac_actor(OBS, spec),
        make_sac_qvalue(OBS, ACT),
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


def make_updater(seed: int, compile: bool | dict) -> SACUpdater:
    torch.manual_seed(seed)
    spec = Bounded(-1.0, 1.0, shape=(ACT,))
    return SACUpdater(
        make_sac_actor(OBS, spec, num_cells=CELLS),
        make_sac_qvalue(OBS, ACT, num_cells=CELLS),
        action_spec=spec,
        compile=compile,
    )


def random_batches(n: int, batch_size: int) -> list[TensorDict]:
    def one() -> TensorDict:
        flags = torch.rand(batch_size, 1) < 0.05
        return TensorDict(
            observation=torch.randn(batch_size, OBS),
            action=torch.rand(batch_size, ACT) * 2 - 1,
            next=TensorDict(
                observation=torch.randn(batch_size, OBS),
                reward=torch.randn(batch_size, 1),
                done=flags,
                terminated=flags.clone(),
                batch_size=[batch_size],
            ),
            batch_size=[batch_size],
        )

    return [one() for _ in range(n)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/sac_update_throughput.json")
    parser.add_argument(
        "--threads", type=int, default=None, help="torch threads (default: torch's)"
    )
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=50, help="updates per timed repeat")
    parser.add_argument("--warmup", type=int, default=10)
    args = parser.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    batches = random_batches(8, args.batch_size)

    variants: dict[str, Callable] = {
        "stock": stock_loop(0),
        "updater": make_updater(0, False).update,
    }
    compile_info: dict[str, dict] = {}
    compiled_variants = (
        ("updater_compile", True),
        ("updater_mincut", {"options": {"custom_partitioner_fn": None, "fallback_random": True}}),
        ("updater_aot", {"backend": "aot_eager"}),
    )
    for name, option in compiled_variants:
        start = time.perf_counter()
        try:
            fn = make_updater(0, option).update
            for i in range(3):  # first calls compile (and may recompile once)
                fn(batches[i])
            variants[name] = fn
            compile_info[name] = {"ok": True, "compile_s": round(time.perf_counter() - start, 2)}
        except Exception as err:  # report, don't hide: torch.compile may not work on every CPU
            compile_info[name] = {
                "ok": False,
                "error": f"{type(err).__name__}: {err}",
                "traceback": traceback.format_exc(limit=3),
            }
    torch.manual_seed(0)
    variants["hand_written"] = hand_written_from(make_updater(0, False)).update

    for fn in variants.values():
        for i in range(args.warmup):
            fn(batches[i % len(batches)])
    rates: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.repeats):  # interleaved: every variant sees the same machine load
        for name, fn in variants.items():
            start = time.perf_counter()
            for i in range(args.steps):
                fn(batches[i % len(batches)])
            rates[name].append(args.steps / (time.perf_counter() - start))

    reference = statistics.median(rates["hand_written"])
    results = {
        name: {
            "updates_per_s": round(statistics.median(r), 1),
            "ratio_to_hand_written": round(statistics.median(r) / reference, 3),
            "all_repeats": [round(x, 1) for x in r],
        }
        for name, r in rates.items()
    }
    print(
        f"threads={torch.get_num_threads()} batch={args.batch_size} "
        f"repeats={args.repeats}x{args.steps} updates"
    )
    print(f"{'variant':<16} {'updates/s':>10} {'ratio':>7}")
    for name, row in results.items():
        print(f"{name:<16} {row['updates_per_s']:>10.1f} {row['ratio_to_hand_written']:>7.3f}")
    for name, info in compile_info.items():
        print(f"{name}: " + (f"compiled in {info['compile_s']} s" if info["ok"] else info["error"]))

    payload = {
        "benchmark": "sac_update_throughput",
        "config": {
            "observation_dim": OBS,
            "action_dim": ACT,
            "num_cells": list(CELLS),
            **vars(args),
        },
        "machine": machine_info(),
        "results": results,
        "compile": compile_info,
    }
    write_json(payload, args.out)

if __name__ == "__main__":
    main()
