"""Throughput of the CVAE world model on Hopper-sized data (obs 11, act 3). Not a test.

Times (a) one model-training epoch of each phase (ELBO, prior distillation, NLL) over 10,000
transitions in batches of 256, and (b) environment-model rollouts of 100,000 start states × 1 step
with a TorchRL policy, and writes transitions/s with the machine's details to a JSON file.

    python benchmarks/world_model_throughput.py [--out benchmarks/results/world_model_throughput.json]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torchrl_cvae.analysis.report import machine_info, write_json
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.data import Bounded, Unbounded

from torchrl_cvae import CVAE, CVAEWorldModel, ELBOLoss, PriorDistillationLoss, WorldModelNLLLoss

OBS, ACT = 11, 3


class UniformPolicy(nn.Module):
    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.rand(*observation.shape[:-1], ACT, device=observation.device) * 2 - 1


def transitions(n: int) -> TensorDict:
    obs, act = torch.randn(n, OBS), torch.rand(n, ACT) * 2 - 1
    mixing = torch.randn(ACT, OBS)
    return TensorDict(
        observation=obs,
        action=act,
        next=TensorDict(observation=obs + 0.05 * act @ mixing, reward=obs[:, :1], batch_size=[n]),
        batch_size=[n],
    )


def time_epoch(loss_module, params, data: TensorDict, batch_size: int) -> float:
    optim = torch.optim.Adam(params, lr=1e-3)
    start = time.perf_counter()
    for index in torch.randperm(data.shape[0]).split(batch_size):
        out = loss_module(data[index])
        loss = sum(v for k, v in out.items() if k.startswith("loss_"))
        optim.zero_grad(set_to_none=True)
        loss.backward()
        optim.step()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/world_model_throughput.json")
    parser.add_argument("--transitions", type=int, default=10_000)
    parser.add_argument("--rollout-states", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    torch.manual_seed(0)

    cvae = CVAE(OBS, ACT)
    data = transitions(args.transitions)
    cvae.fit_normalizers(data)
    phases = {
        "elbo": (ELBOLoss(cvae), list(cvae.parameters())),
        "distill": (PriorDistillationLoss(cvae), list(cvae.prior.parameters())),
        "nll": (WorldModelNLLLoss(cvae), [*cvae.prior.parameters(), *cvae.decoder.parameters()]),
    }
    results: dict[str, dict] = {}
    for name, (loss, params) in phases.items():
        time_epoch(loss, params, data[:1024], 256)  # warm-up
        seconds = [time_epoch(loss, params, data, 256) for _ in range(args.repeats)]
        results[f"train_epoch_{name}"] = dict(
            seconds_median=statistics.median(seconds),
            transitions_per_s=args.transitions / statistics.median(seconds),
        )

    policy = TensorDictModule(UniformPolicy(), in_keys=["observation"], out_keys=["action"])
    start = TensorDict(
        observation=torch.randn(args.rollout_states, OBS), batch_size=[args.rollout_states]
    )
    for validate in (True, False):
        env = CVAEWorldModel(
            cvae,
            observation_spec=Unbounded(shape=(OBS,)),
            action_spec=Bounded(-1.0, 1.0, shape=(ACT,)),
            validate_inputs=validate,
        )
        with torch.no_grad():
            env.rollout(1, policy=policy, tensordict=start[:1000].clone())  # warm-up
            seconds = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                env.rollout(1, policy=policy, tensordict=start.clone())
                seconds.append(time.perf_counter() - t0)
        results[f"rollout_1_step{'' if validate else '_no_validation'}"] = dict(
            seconds_median=statistics.median(seconds),
            transitions_per_s=args.rollout_states / statistics.median(seconds),
        )

    report = dict(
        benchmark="world_model_throughput",
        sizes=dict(
            observation=OBS,
            action=ACT,
            latent=cvae.latent_dim,
            batch_size=256,
            transitions=args.transitions,
            rollout_states=args.rollout_states,
        ),
        results=results,
        machine=machine_info(),
        command="python benchmarks/world_model_throughput.py",
    )
    for name, value in results.items():
        print(
            f"{name:32s} {value['transitions_per_s']:>12,.0f} transitions/s "
            f"({value['seconds_median']:.3f} s)"
        )
    write_json(report, args.out)


if __name__ == "__main__":
    main()
