"""The world model behind TorchRL transforms, wrapped as a real env would be.

    python examples/transforms.py --task reacher --model ensemble

A world model trained briefly on random real steps goes behind ``StepCounter``, ``RewardSum``,
``ObservationNorm`` and ``DoubleToFloat``; ``check_env_specs`` checks the result, and a policy
that reads the normalised observation rolls out from real start states. Two ways to normalise:

* ``--norm new-key`` (default): ``ObservationNorm(..., out_keys=["observation_norm"])``. The
  rollout's ``"observation"`` stays raw, so its states can start the next rollout.
* ``--norm invert``: ``ObservationNorm(..., in_keys_inv=["observation"])`` normalises
  ``"observation"`` in place and undoes it on the way into the model.

Either way start states are raw: TorchRL does not invert transforms on reset inputs. In TorchRL
0.14 ``RewardSum`` sizes its entry from the env's ``batch_size``, so the model is built with
``batch_size=[B]``, B the number of start states.
"""

from __future__ import annotations

import argparse
import sys

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.envs import (
    Compose,
    DoubleToFloat,
    GymEnv,
    ObservationNorm,
    RewardSum,
    StepCounter,
    TransformedEnv,
)
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MLP, TanhModule

from torchrl_cvae import CVAEWorldModel, EnsembleWorldModel
from torchrl_cvae.envs import get_task, get_termination_fn
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", choices=["inverted_pendulum", "reacher"], default="inverted_pendulum")
    p.add_argument("--model", choices=["cvae", "ensemble"], default="cvae")
    p.add_argument("--norm", choices=["new-key", "invert"], default="new-key")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--real-steps", type=int, default=1000, help="random real steps")
    p.add_argument("--model-epochs", type=int, default=20, help="cap per model-training phase")
    p.add_argument("--batch", type=int, default=16, help="start states, B")
    p.add_argument("--horizon", type=int, default=10, help="StepCounter's max_steps")
    p.add_argument("--steps", type=int, default=25, help="rollout length")
    return p.parse_args(argv)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    torch.manual_seed(args.seed)
    task = get_task(args.task)
    real_env = TransformedEnv(GymEnv(task.env_id, max_episode_steps=150), DoubleToFloat())
    real_env.set_seed(args.seed)
    real = real_env.rollout(args.real_steps, break_when_any_done=False).rename(None)

    termination_fn = get_termination_fn(task.termination)
    # batch_size=[B]: RewardSum sizes its entry from it in TorchRL 0.14
    kwargs = dict(termination_fn=termination_fn, start_states=real, batch_size=[args.batch])
    if args.model == "cvae":
        model_env = CVAEWorldModel.from_env(real_env, **kwargs)
        CVAEModelTrainer(model_env.cvae, max_epochs=args.model_epochs).train(real)
    else:
        model_env = EnsembleWorldModel.from_env(real_env, **kwargs)
        EnsembleModelTrainer(model_env.ensemble, max_epochs=args.model_epochs).train(real)
    model_env.set_seed(args.seed)
    real_env.close()

    obs = real["observation"]
    loc, scale = obs.mean(0), obs.std(0).clamp_min(1e-6)
    new_key = args.norm == "new-key"
    where = {"out_keys": ["observation_norm"]} if new_key else {"in_keys_inv": ["observation"]}
    norm = ObservationNorm(loc, scale, in_keys=["observation"], standard_normal=True, **where)
    policy_key = "observation_norm" if new_key else "observation"
    env = TransformedEnv(
        model_env, Compose(DoubleToFloat(), StepCounter(max_steps=args.horizon), RewardSum(), norm)
    )
    check_env_specs(env)  # its resets draw start states from the source

    # An untrained deterministic actor on the normalised observation.
    policy = TensorDictSequential(
        TensorDictModule(
            MLP(in_features=task.observation_dim, out_features=task.action_dim, num_cells=[32]),
            in_keys=[policy_key],
            out_keys=["param"],
        ),
        TanhModule(in_keys=["param"], out_keys=["action"], spec=model_env.action_spec_unbatched),
    )
    start = real[torch.randint(real.numel(), (args.batch,))].select("observation")  # raw
    with torch.no_grad():
        # a clone: TorchRL's reset writes its output (normalised, under --norm invert) into it
        rollout = env.rollout(
            args.steps, policy, tensordict=start.clone(), set_state=True, break_when_any_done=False
        )
    done = rollout["next", "done"].squeeze(-1)
    returns = rollout["next", "episode_reward"][done].squeeze(-1)
    first = rollout["observation"][:, 0]
    starts_raw = bool(torch.allclose(first, start["observation"]))
    starts_normalised = bool(torch.allclose(first, (start["observation"] - loc) / scale, atol=1e-5))
    shapes = {
        ".".join(k) if isinstance(k, tuple) else k: list(v.shape)
        for k, v in rollout.items(True, True)
    }
    for key, shape in sorted(shapes.items()):
        print(f"{key:28s} {shape}")
    kind = (
        "raw" if starts_raw else "normalised" if starts_normalised else "neither raw nor normalised"
    )
    print(
        f"{int(done.sum())} episodes ended (terminated or truncated at {args.horizon} steps); "
        f"mean return {returns.mean().item():.3f}; the first observation is {kind}"
    )
    return {
        "batch_size": list(rollout.shape),
        "shapes": shapes,
        "episode_returns": returns.tolist(),
        "max_step_count": int(rollout["next", "step_count"].max()),
        "first_observation_raw": starts_raw,
        "first_observation_normalised": starts_normalised,
    }


if __name__ == "__main__":
    main()
