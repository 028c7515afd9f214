"""CVAE world model vs MBPO's probabilistic ensemble on the same Hopper-v5 data. Not a test.

Both models at their paper sizes (the CVAE's defaults; the ensemble 7 members x (4 x 200), 5
elites), both trained by this project's trainers (:class:`CVAEModelTrainer`,
:class:`EnsembleModelTrainer`), on the same random-policy Hopper-v5 transitions (obs 11, act 3).
Measured, all in one process so that the ratios compare like with like:

* one training epoch over the training split (batches of 256; the CVAE's three phases separately
  and summed), through the shared fit loop with its hold-out scoring left out, with each trainer's
  training loss eager and compiled (``compile=True``; the first epoch, compilation included, is
  reported apart);
* one whole model-training round to early stopping (all phases, hold-out scoring included);
* imagined rollouts of 100,000 start states x 1 step with a SAC policy (``make_sac_actor``) through
  ``branched_rollout``, for the CVAE and the ensemble in its ``"sampled"`` (only the drawn member)
  and ``"all"`` (every member, then pick: MBPO's code) modes, in ``branched_rollout``'s default
  chunks and in one piece;
* the one-step errors (next state, reward) and NLL on a test set that neither trainer saw (the NLL
  also converted to real units, so that the two models' target standardisations cancel).

    python benchmarks/world_model_efficiency.py [--out results/world_model_efficiency.json]
    python benchmarks/world_model_efficiency.py --quick   # a tiny smoke run, its own output file
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torchrl_cvae.analysis.report import command_line, machine_info, write_json
from tensordict import TensorDictBase
from torchrl.data import Unbounded
from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

from torchrl_cvae import CVAE, CVAEWorldModel, EnsembleWorldModel, GaussianEnsemble
from torchrl_cvae.data.branched_rollout import branched_rollout
from torchrl_cvae.envs import hopper_termination
from torchrl_cvae.modules import make_sac_actor
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer, fit_with_early_stopping

OBS, ACT = 11, 3


def collect(num_steps: int, seed: int) -> TensorDictBase:
    """Random-policy Hopper-v5 transitions, episodes auto-reset."""
    env = TransformedEnv(GymEnv("Hopper-v5"), DoubleToFloat())
    env.set_seed(seed)
    # The random actions are drawn from torch's global stream, which set_seed leaves alone:
    # seeded here, in a fork so that the caller's stream is not moved, the data are the same
    # in every invocation.
    with torch.random.fork_rng(devices=[]), torch.no_grad():
        torch.manual_seed(seed)
        return env.rollout(num_steps, break_when_any_done=False).select(
            "observation", "action", ("next", "observation"), ("next", "reward")
        )


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def one_epoch(module, optimizer, total_loss, batches, device) -> float:
    """Seconds of one epoch of the shared fit loop (the hold-out score replaced by a constant)."""
    sync(device)
    start = time.perf_counter()
    fit_with_early_stopping(
        module,
        optimizer,
        total_loss,
        batches,
        lambda: 0.0,
        max_epochs=1,
        patience=1,
        min_improvement=0.01,
    )
    sync(device)
    return time.perf_counter() - start


def epoch_times(cvae_trainer, ens_trainer, train, repeats, device) -> dict[str, dict]:
    """Median seconds of one epoch per CVAE phase and of the ensemble, on one training split,
    through the trainers' own training losses (compiled if the trainers compile). The warm-up
    epoch's seconds (``first_epoch_seconds``) include compiling."""
    cvae, ens = cvae_trainer.cvae, ens_trainer.ensemble
    cvae.fit_normalizers(train)
    ens.fit_normalizers(train)
    ens_trainer.bootstrap_indices = torch.randint(
        train.shape[0], (ens.num_members, train.shape[0]), device=device
    )
    shuffled = lambda: (  # noqa: E731  (the CVAE trainer's batches)
        train[i] for i in torch.randperm(train.shape[0], device=device).split(256)
    )
    phase_optims = dict(
        elbo=cvae_trainer.elbo_optim, distill=cvae_trainer.distill_optim, nll=cvae_trainer.nll_optim
    )
    cases = {
        f"cvae_{phase}": (cvae, optim, cvae_trainer.phase_losses[phase], shuffled)
        for phase, optim in phase_optims.items()
    }
    cases["ensemble"] = (
        ens,
        ens_trainer.optim,
        ens_trainer.total_loss,
        lambda: (train[i] for i in ens_trainer._epoch_indices()),
    )
    out = {}
    for name, (module, optim, loss, batches) in cases.items():
        first = one_epoch(module, optim, loss, batches, device)  # warm-up (and compilation)
        seconds = [one_epoch(module, optim, loss, batches, device) for _ in range(repeats)]
        out[name] = dict(
            seconds_median=statistics.median(seconds),
            seconds=seconds,
            first_epoch_seconds=first,
            compiled=loss.compiled,
        )
    out["cvae_all_phases"] = dict(
        seconds_median=sum(out[f"cvae_{p}"]["seconds_median"] for p in ("elbo", "distill", "nll"))
    )
    return out


def rollout_times(envs, actor, states: TensorDictBase, repeats, device) -> dict[str, dict]:
    """Each env's rollouts in ``branched_rollout``'s default chunks and, as ``<name>_one_piece``,
    all start states at once (as before chunking existed), repeats interleaved."""
    runs = {name: (env, {}) for name, env in envs.items()}
    runs.update({f"{name}_one_piece": (env, dict(chunk_size=None)) for name, env in envs.items()})
    seconds = {name: [] for name in runs}
    for env, kwargs in runs.values():
        branched_rollout(env, actor, states[:1000], 1, **kwargs)  # warm-up
    for _ in range(repeats):
        for name, (env, kwargs) in runs.items():
            sync(device)
            start = time.perf_counter()
            branched_rollout(env, actor, states, 1, **kwargs)
            sync(device)
            seconds[name].append(time.perf_counter() - start)
    out = {}
    for name, times in seconds.items():
        median = statistics.median(times)
        out[name] = dict(
            seconds_median=median, seconds=times, transitions_per_s=states.shape[0] / median
        )
    return out


def rollout_ratios(roll: dict) -> dict[str, float]:
    """Seconds of the CVAE's rollouts over the drawn-member ensemble's, and of all members over
    the drawn one, chunked (the default) and in one piece; and what chunking saves each model."""
    out = {}
    for suffix in ("", "_one_piece"):
        sampled = roll[f"ensemble_sampled{suffix}"]["seconds_median"]
        out[f"rollout_cvae_over_ensemble_sampled{suffix}"] = (
            roll[f"cvae{suffix}"]["seconds_median"] / sampled
        )
        out[f"rollout_all_over_sampled{suffix}"] = (
            roll[f"ensemble_all{suffix}"]["seconds_median"] / sampled
        )
    for name in ("cvae", "ensemble_sampled", "ensemble_all"):
        out[f"rollout_chunking_speedup_{name}"] = (
            roll[f"{name}_one_piece"]["seconds_median"] / roll[name]["seconds_median"]
        )
    return out


def model_quality(trainer, test: TensorDictBase, target_normalizer) -> dict[str, float]:
    metrics = trainer.evaluate(test)
    # NLL of standardised targets + log|Jacobian| of the standardisation = NLL in real units
    log_std = target_normalizer.std.log().sum().item()
    return dict(
        one_step_mse=metrics["one_step_mse"],
        reward_mse=metrics["reward_mse"],
        env_nll_standardised=metrics["env_nll"],
        env_nll_real_units=metrics["env_nll"] + log_std,
        zero_change_mse=metrics["zero_change_mse"],
        constant_reward_mse=metrics["constant_reward_mse"],
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    parser.add_argument("--transitions", type=int, default=10_000)
    parser.add_argument("--test-transitions", type=int, default=2_000)
    parser.add_argument("--rollout-states", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--max-epochs", type=int, default=200, help="cap of each training phase")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--quick", action="store_true", help="tiny sizes: checks the script runs")
    parser.add_argument(
        "--rollouts-only",
        action="store_true",
        help="train each model one round (use a small --max-epochs) and time only the rollouts",
    )
    args = parser.parse_args()
    if args.quick:
        args.transitions, args.test_transitions, args.rollout_states = 600, 300, 2_000
        args.repeats, args.max_epochs = 1, 2
    out_path = args.out or (
        "benchmarks/results/world_model_efficiency_quick.json"
        if args.quick
        else "benchmarks/results/world_model_efficiency.json"
    )
    device = torch.device(args.device)
    torch.manual_seed(0)
    data = collect(args.transitions, seed=0).to(device)
    test = collect(args.test_transitions, seed=1).to(device)

    n_train = args.transitions - min(int(0.2 * args.transitions), 5000)
    results: dict[str, dict] = {}
    # Each model's training loss eager and compiled (TotalLoss, inductor), fresh models each time.
    for key, compile in (
        () if args.rollouts_only else (("train_epoch", False), ("train_epoch_compiled", True))
    ):
        cvae_trainer = CVAEModelTrainer(CVAE(OBS, ACT).to(device), compile=compile)
        ens_trainer = EnsembleModelTrainer(GaussianEnsemble(OBS, ACT).to(device), compile=compile)
        results[key] = epoch_times(cvae_trainer, ens_trainer, data[:n_train], args.repeats, device)

    # Whole rounds, on fresh models and trainers (the epoch timing above trained the others).
    cvae = CVAE(OBS, ACT).to(device)
    ens = GaussianEnsemble(OBS, ACT).to(device)
    cvae_trainer = CVAEModelTrainer(cvae, max_epochs=args.max_epochs)
    ens_trainer = EnsembleModelTrainer(ens, max_epochs=args.max_epochs)
    rounds = {}
    for name, trainer in (("cvae", cvae_trainer), ("ensemble", ens_trainer)):
        sync(device)
        metrics = trainer.train(data)
        sync(device)
        rounds[name] = {k: v for k, v in metrics.items() if k.endswith("epochs") or k == "seconds"}
        rounds[name]["holdout"] = {k: v for k, v in metrics.items() if k.startswith("holdout_")}
    results["train_round"] = rounds
    # The same rounds with compiled training losses, on fresh models. The compiled epochs above
    # left inductor's on-disk caches warm, so these seconds include tracing but little compiling.
    results["train_round_compiled"] = {}
    for name, trainer in (
        ()
        if args.rollouts_only
        else (
            (
                "cvae",
                CVAEModelTrainer(
                    CVAE(OBS, ACT).to(device), max_epochs=args.max_epochs, compile=True
                ),
            ),
            (
                "ensemble",
                EnsembleModelTrainer(
                    GaussianEnsemble(OBS, ACT).to(device), max_epochs=args.max_epochs, compile=True
                ),
            ),
        )
    ):
        sync(device)
        metrics = trainer.train(data)
        sync(device)
        results["train_round_compiled"][name] = {
            k: v for k, v in metrics.items() if k.endswith("epochs") or k == "seconds"
        }
    results["test_quality"] = dict(
        cvae=model_quality(cvae_trainer, test, cvae.target_normalizer),
        ensemble=model_quality(ens_trainer, test, ens.target_normalizer),
    )

    env_kwargs = dict(termination_fn=hopper_termination, validate_inputs=False, device=device)
    specs = dict(observation_spec=Unbounded(shape=(OBS,)))
    real = TransformedEnv(GymEnv("Hopper-v5"), DoubleToFloat())
    specs["action_spec"] = real.action_spec_unbatched
    actor = make_sac_actor(OBS, real.action_spec_unbatched).to(device)
    ens_all = GaussianEnsemble(OBS, ACT, rollout_mode="all").to(device)
    ens_all.load_state_dict(ens.state_dict())
    envs = {
        "cvae": CVAEWorldModel(cvae, **specs, **env_kwargs),
        "ensemble_sampled": EnsembleWorldModel(ens, **specs, **env_kwargs),
        "ensemble_all": EnsembleWorldModel(ens_all, **specs, **env_kwargs),
    }
    states = data[torch.randint(data.shape[0], (args.rollout_states,), device=device)]
    results["rollout_1_step"] = rollout_times(envs, actor, states, args.repeats, device)
    if args.rollouts_only:
        results["ratios"] = rollout_ratios(results["rollout_1_step"])
        print("ratios", results["ratios"])
        write_json(
            dict(
                benchmark="world_model_efficiency (rollouts only)",
                sizes=dict(rollout_states=args.rollout_states, max_epochs=args.max_epochs),
                results=results,
                machine=machine_info(),
                command=command_line(),
            ),
            out_path,
        )
        return

    epoch, roll = results["train_epoch"], results["rollout_1_step"]
    compiled = results["train_epoch_compiled"]
    fastest = {
        name: min(epoch[name]["seconds_median"], compiled[name]["seconds_median"])
        for name in ("cvae_elbo", "cvae_all_phases", "ensemble")
    }
    results["ratios"] = dict(
        cvae_elbo_over_ensemble_epoch=epoch["cvae_elbo"]["seconds_median"]
        / epoch["ensemble"]["seconds_median"],
        cvae_elbo_over_ensemble_epoch_compiled=compiled["cvae_elbo"]["seconds_median"]
        / compiled["ensemble"]["seconds_median"],
        # each model on its faster path (eager or compiled)
        cvae_elbo_over_ensemble_epoch_fastest=fastest["cvae_elbo"] / fastest["ensemble"],
        cvae_all_phases_over_ensemble_epoch_fastest=fastest["cvae_all_phases"]
        / fastest["ensemble"],
        ensemble_over_cvae_epoch=epoch["ensemble"]["seconds_median"]
        / epoch["cvae_all_phases"]["seconds_median"],
        ensemble_over_cvae_round=rounds["ensemble"]["seconds"] / rounds["cvae"]["seconds"],
        cvae_over_ensemble_round_compiled=results["train_round_compiled"]["cvae"]["seconds"]
        / results["train_round_compiled"]["ensemble"]["seconds"],
        **rollout_ratios(roll),
    )
    report = dict(
        benchmark="world_model_efficiency",
        sizes=dict(
            observation=OBS,
            action=ACT,
            transitions=args.transitions,
            test_transitions=args.test_transitions,
            rollout_states=args.rollout_states,
            batch_size=256,
            max_epochs=args.max_epochs,
            cvae=dict(
                latent=cvae.latent_dim, encoder=(200,) * 3, prior=(200,) * 3, decoder=(200,) * 2
            ),
            ensemble=dict(members=ens.num_members, elites=ens.num_elites, cells=ens.num_cells),
            sac_actor=(256, 256),
        ),
        quick=args.quick,
        device=str(device),
        results=results,
        machine=machine_info(),
        command=command_line(),
    )
    for name, value in epoch.items():
        print(f"epoch   {name:20s} {value['seconds_median']:8.3f} s eager")
    for name, value in compiled.items():
        print(f"epoch   {name:20s} {value['seconds_median']:8.3f} s compiled")
    for name, value in rounds.items():
        print(f"round   {name:20s} {value['seconds']:8.1f} s  {value}")
    for name, value in roll.items():
        print(f"rollout {name:20s} {value['transitions_per_s']:>12,.0f} transitions/s")
    for name, value in results["test_quality"].items():
        print(f"test    {name:20s} {value}")
    print("ratios", results["ratios"])
    write_json(report, out_path)


if __name__ == "__main__":
    main()
