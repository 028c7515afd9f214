"""Why a CVAE model-training round runs to its epoch cap, and what NLL fine-tuning does to the prior. Not a test.

Paper-size CVAE (``CVAE(11, 3)``: latent 14, encoder/prior 3 x 200, decoder 2 x 200) trained by
:class:`~torchrl_cvae.trainers.CVAEModelTrainer` with configs/model/cvae.yaml's settings
(max_epochs 100, patience 5, min_improvement 1%, score = hold-out MSE of the standardised
targets) on random-policy Hopper-v5 transitions, for each seed: rounds on the first 5,000 and then
all 10,000 transitions (a round = one ``train()`` call on all data so far, weights and Adam states
carried over). Nothing in the library is changed; the script wraps the trainer module's
``fit_with_early_stopping`` and ``holdout_split`` while ``train()`` runs:

* ELBO phase: the wrapped fit runs with a safety cap (``--safety-epochs``) instead of 100 and
  records, every epoch, the trainer's score (decoder-mean MSE with z drawn from the encoder,
  common random numbers) per target dimension, the same MSE with z = the encoder mean and with
  z = the prior mean (the environment model's path), the KL and the mean encoder/prior scales. It
  replays the early-stopping rule itself and, at epoch 100, captures what the capped fit would
  return (best weights so far, Adam state, RNG state); after the long fit it puts that capture
  back, so the rest of the round is exactly the capped round. The long fit gives the epochs at
  cap 200 and with no cap (up to the safety cap).
* Distillation and NLL phases: per-epoch score, hold-out prior KL and prior scale. Right before
  the NLL phase the model, the Adam state and the RNG state are snapshotted; ``finetune_nll=False``
  of the same round is that snapshot (the round is identical up to there).
* After ``train()``: the latent statistics (per latent dimension: encoder/prior loc mean and
  spread, mean scale, the KL split into variance-ratio, mean and log terms) before and after the
  fine-tuning; ``evaluate()`` metrics; MMD² between encoder means of real hold-out transitions and
  prior means (or samples) of other hold-out (s, a) (eq. 10's features, AMPO's bandwidths), and a
  short :class:`~torchrl_cvae.trainers.MMDAdapter` run on a copy; and the remedies, each from
  the snapshot or the fine-tuned state: ``no_finetune``, ``finetune_then_redistill`` (eq. 8 again
  after eq. 9), ``finetune_with_kl`` (eq. 9 + KL(sg[q] || p), prior + decoder) and
  ``finetune_decoder_only`` (eq. 9, prior frozen). The model and RNG are then restored, so the
  next round continues the default chain.
* The MBPO ensemble (``GaussianEnsemble(11, 3)``, 7 x 4 x 200, trainer defaults with no epoch
  cap but the safety cap) on the same data and rounds: its per-member score curve and stop epoch.

    OMP_NUM_THREADS=1 python benchmarks/cvae_round_diagnostics.py \
        [--seeds 0 1] [--rounds 5000 10000] [--out benchmarks/results/cvae_round_diagnostics.json]
    OMP_NUM_THREADS=1 python benchmarks/cvae_round_diagnostics.py --quick  # smoke run, own file
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import time
from typing import Any

import torch
from _report import machine_info, write_json
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type

import torchrl_cvae.trainers.cvae_model_trainer as cvae_trainer_module
import torchrl_cvae.trainers.ensemble_model_trainer as ensemble_trainer_module
from torchrl_cvae import CVAE, GaussianEnsemble
from torchrl_cvae.modules.cvae import (
    CONDITION_KEY,
    POSTERIOR_LOC,
    POSTERIOR_SCALE,
    PRIOR_LOC,
    PRIOR_SCALE,
    TARGET_KEY,
)
from torchrl_cvae.objectives import MMDLoss
from torchrl_cvae.objectives.functional import gaussian_kl
from torchrl_cvae.trainers import CVAEModelTrainer, EnsembleModelTrainer, MMDAdapter
from torchrl_cvae.trainers.early_stopping import FitResult, holdout_score

OBS, ACT = 11, 3
#: Hopper-v5 observation: qpos[1:] (z, torso angle, thigh, leg, foot) and qvel (vx, vz, torso,
#: thigh, leg, foot angular velocities); the CVAE's target is (Δs, r).
TARGET_NAMES = [
    *(
        f"d_{n}"
        for n in (
            "z",
            "angle",
            "thigh",
            "leg",
            "foot",
            "vx",
            "vz",
            "v_angle",
            "v_thigh",
            "v_leg",
            "v_foot",
        )
    ),
    "reward",
]
#: configs/model/cvae.yaml
CVAE_CONFIG = dict(
    lr=1e-3,
    weight_decay=0.0,
    batch_size=256,
    holdout_ratio=0.2,
    max_holdout=5000,
    max_epochs=100,
    patience=5,
    min_improvement=0.01,
    early_stopping_metric="mse",
    distill=True,
    finetune_nll=True,
    kl_coeff=1.0,
    num_samples=1,
    bound_coeff=0.01,
)
CAPS = (100, 200)


# ------------------------------------------------------------------------------------------ data
def collect(num_steps: int, seed: int, chunk: int = 1000) -> TensorDictBase:
    """Random-policy Hopper-v5 transitions in rollouts of ``chunk`` steps, episodes auto-reset."""
    torch.manual_seed(seed)  # the random actions come from the action spec's torch sampler
    env = TransformedEnv(GymEnv("Hopper-v5"), DoubleToFloat())
    env.set_seed(seed)
    parts = []
    with torch.no_grad():
        for _ in range(math.ceil(num_steps / chunk)):
            parts.append(
                env.rollout(chunk, break_when_any_done=False).select(
                    "observation", "action", ("next", "observation"), ("next", "reward")
                )
            )
    env.close()
    return torch.cat(parts)[:num_steps].clone()


# ----------------------------------------------------------------------------------- diagnostics
def _inputs(td: TensorDictBase) -> TensorDictBase:
    return td.select("observation", "action", ("next", "observation"), ("next", "reward"))


@torch.no_grad()
def epoch_diagnostics(cvae: CVAE, holdout: TensorDictBase) -> dict[str, Any]:
    """Per-dim standardised MSEs of the three decoder paths, KL and mean scales on ``holdout``."""
    t = len(TARGET_NAMES)

    def chunk_stats(td: TensorDictBase) -> torch.Tensor:
        td = cvae.prior(cvae.encoder(cvae.target(cvae.condition(_inputs(td)))))
        q_loc, q_scale = td.get(POSTERIOR_LOC), td.get(POSTERIOR_SCALE)
        p_loc, p_scale = td.get(PRIOR_LOC), td.get(PRIOR_SCALE)
        y, x = td.get(CONDITION_KEY), td.get(TARGET_KEY)
        # the trainer's score: z = q_loc + q_scale * eps (eps drawn first under seed 0, as there)
        z = q_loc + q_scale * torch.randn_like(q_loc)
        sampled, _ = cvae.decoder.module(z, y)
        at_q_mean, _ = cvae.decoder.module(q_loc, y)
        at_p_mean, _ = cvae.decoder.module(p_loc, y)
        return torch.cat(
            [
                (sampled - x).pow(2).mean(0),
                (at_q_mean - x).pow(2).mean(0),
                (at_p_mean - x).pow(2).mean(0),
                gaussian_kl(q_loc, q_scale, p_loc, p_scale).mean()[None],
                q_scale.mean()[None],
                p_scale.mean()[None],
            ]
        )

    v = holdout_score(chunk_stats, holdout).tolist()
    std2 = cvae.target_normalizer.std.pow(2).tolist()
    prior_path = v[2 * t : 3 * t]
    return dict(
        score_per_dim=v[:t],
        posterior_mean_mse=sum(v[t : 2 * t]) / t,
        prior_path_mse=sum(prior_path) / t,
        prior_path_per_dim=prior_path,
        # the environment model's (prior mean -> decoder mean) one-step MSE of s' in real units
        prior_path_one_step_mse=sum(m * s for m, s in zip(prior_path[:OBS], std2[:OBS])) / OBS,
        kl=v[3 * t],
        posterior_scale=v[3 * t + 1],
        prior_scale=v[3 * t + 2],
    )


@torch.no_grad()
def latent_stats(cvae: CVAE, holdout: TensorDictBase) -> dict[str, Any]:
    """Encoder and prior statistics per latent dim, and the hold-out KL split into its terms."""
    td = cvae.prior(cvae.encoder(cvae.target(cvae.condition(_inputs(holdout)))))
    q_loc, q_scale = td.get(POSTERIOR_LOC), td.get(POSTERIOR_SCALE)
    p_loc, p_scale = td.get(PRIOR_LOC), td.get(PRIOR_SCALE)
    ratio = (q_scale / p_scale).pow(2)
    var_term = 0.5 * (ratio - 1.0).mean(0)
    mean_term = 0.5 * ((q_loc - p_loc) / p_scale).pow(2).mean(0)
    log_term = -0.5 * ratio.log().mean(0)

    def r(x: torch.Tensor) -> list[float]:
        return [round(float(v), 6) for v in x]

    per_dim = dict(
        encoder_loc_mean=r(q_loc.mean(0)),
        encoder_loc_std=r(q_loc.std(0)),
        encoder_scale_mean=r(q_scale.mean(0)),
        prior_loc_mean=r(p_loc.mean(0)),
        prior_loc_std=r(p_loc.std(0)),
        prior_scale_mean=r(p_scale.mean(0)),
        prior_scale_min=r(p_scale.min(0).values),
        loc_gap_rms=r((q_loc - p_loc).pow(2).mean(0).sqrt()),
        kl_var_term=r(var_term),
        kl_mean_term=r(mean_term),
        kl_log_term=r(log_term),
    )
    gm = lambda x: float(x.log().mean().exp())  # noqa: E731  (geometric mean)
    return dict(
        kl=float((var_term + mean_term + log_term).sum()),
        kl_var_term=float(var_term.sum()),
        kl_mean_term=float(mean_term.sum()),
        kl_log_term=float(log_term.sum()),
        encoder_scale_geomean=gm(q_scale),
        prior_scale_geomean=gm(p_scale),
        prior_scale_median=float(p_scale.median()),
        encoder_scale_median=float(q_scale.median()),
        loc_gap_rms=float((q_loc - p_loc).pow(2).mean().sqrt()),
        encoder_loc_spread=float(q_loc.std(0).mean()),
        prior_loc_spread=float(p_loc.std(0).mean()),
        prior_max_log_var=r(cvae.prior.module.max_log_var.detach()),
        prior_min_log_var=r(cvae.prior.module.min_log_var.detach()),
        per_dim=per_dim,
    )


@torch.no_grad()
def sampled_one_step_mse(cvae: CVAE, holdout: TensorDictBase) -> float:
    """One-step MSE of s' (real units) with z ~ prior (as in imagination) and the decoder mean."""
    with torch.random.fork_rng():
        torch.manual_seed(0)
        td = cvae.prior(cvae.condition(holdout.select("observation", "action")))
        p_loc, p_scale = td.get(PRIOR_LOC), td.get(PRIOR_SCALE)
        z = p_loc + p_scale * torch.randn_like(p_loc)
        loc, _ = cvae.decoder.module(z, td.get(CONDITION_KEY))
    delta = cvae.target_normalizer.denormalize(loc)[..., :OBS]
    pred = holdout.get("observation") + delta
    return float((pred - holdout.get(("next", "observation"))).pow(2).mean())


@torch.no_grad()
def mmd_values(cvae: CVAE, holdout: TensorDictBase, batches: int = 8, batch: int = 256) -> dict:
    """MMD² (eq. 10, AMPO's bandwidths) of encoder features of real hold-out transitions vs prior
    features of other hold-out (s, a): what adaptation would see if the model's state-action
    distribution were the real one. ``feature="mean"`` is the library default."""
    out = {}
    for feature in ("mean", "sample"):
        loss = MMDLoss(cvae, feature=feature)
        values = []
        with torch.random.fork_rng():
            torch.manual_seed(0)
            for _ in range(batches):
                real = holdout[torch.randint(holdout.shape[0], (batch,))]
                model = holdout[torch.randint(holdout.shape[0], (batch,))]
                values.append(
                    float(
                        loss(TensorDict(real=real, model=model.select("observation", "action")))[
                            "mmd"
                        ]
                    )
                )
        out[f"mmd2_{feature}"] = sum(values) / len(values)
    return out


def adaptation_probe(
    cvae: CVAE, trainer: CVAEModelTrainer, train: TensorDictBase, holdout: TensorDictBase, steps: int
) -> dict:
    """``steps`` MMDAdapter steps (defaults) on a copy, with the training (s, a) as the model data:
    how much the MMD moves the prior and what it does to the one-step error."""
    model = copy.deepcopy(cvae)
    probe = CVAEModelTrainer(model, **CVAE_CONFIG)
    with torch.random.fork_rng():
        torch.manual_seed(1)
        out = MMDAdapter(model).adapt(train, train.select("observation", "action"), steps=steps)
    after = probe.evaluate(holdout)
    return dict(
        mmd_first=out["mmd_first"],
        mmd_last=out["mmd_last"],
        one_step_mse_after=after["one_step_mse"],
        prior_kl_after=after["prior_kl"],
        prior_scale_geomean_after=latent_stats(model, holdout)["prior_scale_geomean"],
    )


def model_report(
    cvae: CVAE,
    trainer: CVAEModelTrainer,
    train: TensorDictBase,
    holdout: TensorDictBase,
    adapt_steps: int,
) -> dict:
    metrics = trainer.evaluate(holdout)
    stats = latent_stats(cvae, holdout)
    return dict(
        evaluate=metrics,
        one_step_mse_z_sampled=sampled_one_step_mse(cvae, holdout),
        latent={k: v for k, v in stats.items()},
        mmd=mmd_values(cvae, holdout),
        adaptation=adaptation_probe(cvae, trainer, train, holdout, adapt_steps)
        if adapt_steps
        else None,
    )


# --------------------------------------------------------------------------- early-stopping replay
class StopReplay:
    """The early-stopping rule of ``fit_with_early_stopping`` (scalar score), replayed outside."""

    def __init__(self, first: float, patience: int, min_improvement: float) -> None:
        self.best, self.patience, self.min_improvement = first, patience, min_improvement
        self.stale, self.stopped_at, self.last_improvement = 0, None, 0
        self.best_epoch = 0

    def step(self, epoch: int, score: float) -> bool:
        improved = (self.best - score) / max(abs(self.best), 1e-8) > self.min_improvement
        if improved:
            self.best, self.stale, self.best_epoch = score, 0, epoch
        else:
            self.stale += 1
            if self.stale >= self.patience and self.stopped_at is None:
                self.stopped_at = epoch
        return improved


def stop_epoch(curve: list[float], cap: int | None, patience: int, min_improvement: float) -> dict:
    """Epochs run and best epoch of the rule on ``curve`` (curve[0] = the score before training)."""
    replay = StopReplay(curve[0], patience, min_improvement)
    for epoch, score in enumerate(curve[1:], start=1):
        replay.step(epoch, score)
        if replay.stopped_at is not None or (cap is not None and epoch >= cap):
            return dict(epochs=epoch, best_epoch=replay.best_epoch, best=replay.best, hit=False)
    return dict(epochs=len(curve) - 1, best_epoch=replay.best_epoch, best=replay.best, hit=True)


# ------------------------------------------------------------------------------ instrumented round
class Instrument:
    """Wraps the trainer module's ``fit_with_early_stopping`` / ``holdout_split`` for one ``train()``."""

    def __init__(self, cvae: CVAE, safety_epochs: int) -> None:
        self.cvae, self.safety_epochs = cvae, safety_epochs
        self.phases: dict[str, dict] = {}
        self.train = self.holdout = None
        self.snapshot: dict | None = None
        self.diag_seconds = 0.0

    def __enter__(self) -> Instrument:
        self._fit = cvae_trainer_module.fit_with_early_stopping
        self._split = cvae_trainer_module.holdout_split
        cvae_trainer_module.fit_with_early_stopping = self.fit
        cvae_trainer_module.holdout_split = self.split
        return self

    def __exit__(self, *exc) -> None:
        cvae_trainer_module.fit_with_early_stopping = self._fit
        cvae_trainer_module.holdout_split = self._split

    def split(self, *args, **kwargs):
        self.train, self.holdout = self._split(*args, **kwargs)
        return self.train, self.holdout

    def _diag(self, fn):
        t0 = time.perf_counter()
        out = fn()
        self.diag_seconds += time.perf_counter() - t0
        return out

    def fit(self, module, optimizer, loss_fn, epoch_batches, score_fn, **kw) -> FitResult:
        phase = kw["desc"].split("/")[-1]
        cap, patience, min_imp = kw["max_epochs"], kw["patience"], kw["min_improvement"]
        rec: dict[str, Any] = dict(scores=[], seconds=[], diag=[])
        self.phases[phase] = rec
        start = time.perf_counter()
        if phase == "nll":  # what finetune_nll=False would leave, and where the remedies start
            self.snapshot = dict(
                state=copy.deepcopy(self.cvae.state_dict()),
                nll_optim=copy.deepcopy(optimizer.state_dict()),
                rng=torch.get_rng_state(),
            )
        replay: StopReplay | None = None
        capture: dict | None = None
        best_state = None

        def wrapped_score():
            nonlocal replay, capture, best_state
            score = score_fn()
            epoch = len(rec["scores"])
            rec["scores"].append(score)
            rec["seconds"].append(time.perf_counter() - start)
            if phase == "elbo":
                rec["diag"].append(self._diag(lambda: epoch_diagnostics(self.cvae, self.holdout)))
            else:
                rec["diag"].append(
                    self._diag(
                        lambda: dict(
                            (k, v)
                            for k, v in epoch_diagnostics(self.cvae, self.holdout).items()
                            if k in ("kl", "prior_scale", "prior_path_mse", "prior_path_one_step_mse")
                        )
                    )
                )
            if phase == "elbo":
                if replay is None:
                    replay = StopReplay(score, patience, min_imp)
                    best_state = copy.deepcopy(module.state_dict())
                elif replay.step(epoch, score):
                    best_state = copy.deepcopy(module.state_dict())
                if epoch == cap and replay.stopped_at is None:  # what the capped fit returns
                    capture = dict(
                        state=copy.deepcopy(best_state),
                        optim=copy.deepcopy(optimizer.state_dict()),
                        rng=torch.get_rng_state(),
                        best=replay.best,
                        seconds=time.perf_counter() - start,
                    )
            return score

        if phase == "elbo":
            kw = dict(kw, max_epochs=self.safety_epochs)
        result = self._fit(module, optimizer, loss_fn, epoch_batches, wrapped_score, **kw)
        rec["epochs_run"] = result.epochs
        rec["seconds_total"] = time.perf_counter() - start
        if capture is not None:
            rec["long_fit_best"] = result.best
            module.load_state_dict(capture["state"])
            optimizer.load_state_dict(capture["optim"])
            torch.set_rng_state(capture["rng"])
            return FitResult(epochs=cap, best=capture["best"], nonfinite_steps=result.nonfinite_steps)
        return result


def run_phase(cvae, optimizer, loss_fn, train, holdout, score, *, batch_size, patience, cap):
    """One phase through the shared fit loop, batches and score as the trainer's ``_fit``."""
    from torchrl_cvae.trainers.early_stopping import fit_with_early_stopping

    scores: list[float] = []

    def score_fn():
        scores.append(holdout_score(score, holdout))
        return scores[-1]

    start = time.perf_counter()
    result = fit_with_early_stopping(
        cvae,
        optimizer,
        loss_fn,
        lambda: (train[i] for i in torch.randperm(train.shape[0]).split(batch_size)),
        score_fn,
        max_epochs=cap,
        patience=patience,
        min_improvement=CVAE_CONFIG["min_improvement"],
    )
    return dict(
        epochs=result.epochs, best=result.best, seconds=time.perf_counter() - start, scores=scores
    )


def remedies(
    cvae: CVAE,
    trainer: CVAEModelTrainer,
    inst: Instrument,
    adapt_steps: int,
) -> dict[str, dict]:
    """Each remedy from the pre-fine-tuning snapshot (or the fine-tuned model), then evaluated."""
    train, holdout = inst.train, inst.holdout
    finetuned_state = copy.deepcopy(cvae.state_dict())
    cfg = dict(
        batch_size=CVAE_CONFIG["batch_size"],
        patience=CVAE_CONFIG["patience"],
        cap=CVAE_CONFIG["max_epochs"],
    )
    mse = lambda chunk: trainer.nll_loss(chunk)["mse"]  # noqa: E731  (the trainer's NLL score)
    out: dict[str, dict] = {}

    # finetune_nll=False: the snapshot itself.
    cvae.load_state_dict(inst.snapshot["state"])
    out["no_finetune"] = dict(fit=None, **model_report(cvae, trainer, train, holdout, adapt_steps))

    def from_snapshot(params):
        cvae.load_state_dict(inst.snapshot["state"])
        torch.set_rng_state(inst.snapshot["rng"])
        return torch.optim.Adam(params, lr=CVAE_CONFIG["lr"])

    # Eq. 9 + KL(sg[q] || p): the prior stays a distillation of the encoder while it serves eq. 9.
    optim = from_snapshot([*cvae.prior.parameters(), *cvae.decoder.parameters()])
    optim.load_state_dict(inst.snapshot["nll_optim"])

    def nll_plus_kl(batch):
        loss = sum(v for k, v in trainer.nll_loss(batch).items() if k.startswith("loss_"))
        return loss + trainer.distill_loss(batch)["loss_prior_kl"]

    fit = run_phase(cvae, optim, nll_plus_kl, train, holdout, mse, **cfg)
    out["finetune_with_kl"] = dict(fit=fit, **model_report(cvae, trainer, train, holdout, adapt_steps))

    # Eq. 9 on the decoder only: the distilled prior is kept.
    optim = from_snapshot(list(cvae.decoder.parameters()))

    def nll_only(batch):
        return sum(v for k, v in trainer.nll_loss(batch).items() if k.startswith("loss_"))

    fit = run_phase(cvae, optim, nll_only, train, holdout, mse, **cfg)
    out["finetune_decoder_only"] = dict(fit=fit, **model_report(cvae, trainer, train, holdout, 0))

    # Eq. 9 as the trainer runs it, then eq. 8 again (prior only; a fresh Adam).
    cvae.load_state_dict(finetuned_state)
    optim = torch.optim.Adam(cvae.prior.parameters(), lr=CVAE_CONFIG["lr"])
    fit = run_phase(
        cvae,
        optim,
        lambda b: trainer.distill_loss(b)["loss_prior_kl"],
        train,
        holdout,
        lambda chunk: trainer.distill_loss(chunk)["prior_kl"],
        **cfg,
    )
    out["finetune_then_redistill"] = dict(fit=fit, **model_report(cvae, trainer, train, holdout, 0))
    cvae.load_state_dict(finetuned_state)
    return out


# ------------------------------------------------------------------------------------- analysis
def summarise_elbo(rec: dict, patience: int, min_improvement: float, window: int = 20) -> dict:
    scores = rec["scores"]
    diag = rec["diag"]
    n = len(scores) - 1
    stops = {
        f"cap_{c}": stop_epoch(scores, c, patience, min_improvement) for c in (*CAPS, None)
    }
    stops["cap_None"]["hit_safety_cap"] = stops["cap_None"].pop("hit")
    for key in stops:
        stops[key].pop("hit", None)
        epochs = stops[key]["epochs"]
        stops[key]["seconds"] = rec["seconds"][epochs]
        b = stops[key]["best_epoch"]
        stops[key]["prior_path_mse_at_best"] = diag[b]["prior_path_mse"]
        stops[key]["prior_path_one_step_mse_at_best"] = diag[b]["prior_path_one_step_mse"]
        stops[key]["score_per_dim_at_best"] = diag[b]["score_per_dim"]
    # new bests (the rule's improvements) in the epochs before the 100 cap
    replay = StopReplay(scores[0], patience, min_improvement)
    improvements = []
    for epoch, s in enumerate(scores[1:], start=1):
        prev = replay.best
        if replay.step(epoch, s):
            improvements.append(dict(epoch=epoch, relative=(prev - s) / abs(prev)))
    end = min(CAPS[0], n)
    lo = max(1, end - window)
    xs = list(range(lo, end + 1))
    ys = [math.log(scores[e]) for e in xs]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    resid = [y - (my + slope * (x - mx)) for x, y in zip(xs, ys)]
    noise = (sum(r * r for r in resid) / (len(resid) - 2)) ** 0.5
    # which dims carry the score at the cap, and its decrease from epoch 50 to the cap
    at_cap = diag[end]["score_per_dim"]
    at_half = diag[min(50, end)]["score_per_dim"]
    t = len(TARGET_NAMES)
    drop = [a - b for a, b in zip(at_half, at_cap)]
    return dict(
        epochs_recorded=n,
        stops=stops,
        improvements_before_cap=[i for i in improvements if i["epoch"] <= end],
        num_improvements_epochs_51_to_cap=sum(1 for i in improvements if 50 < i["epoch"] <= end),
        trend_window=[lo, end],
        trend_relative_change_per_epoch=math.expm1(slope),
        epochs_per_1pct_by_trend=(0.01 / -math.expm1(slope)) if slope < 0 else None,
        noise_relative_std=noise,
        score_share_at_cap={TARGET_NAMES[i]: at_cap[i] / sum(at_cap) for i in range(t)},
        score_drop_share_50_to_cap={
            TARGET_NAMES[i]: drop[i] / sum(drop) if sum(drop) else None for i in range(t)
        },
        score_per_dim_at={
            str(e): diag[e]["score_per_dim"] for e in sorted({1, 10, 25, 50, end, n}) if e <= n
        },
        # the score (z ~ encoder, CRN) against the same MSE with z = encoder mean / prior mean
        score_vs_paths_at_cap=dict(
            score=scores[end],
            posterior_mean_mse=diag[end]["posterior_mean_mse"],
            prior_path_mse=diag[end]["prior_path_mse"],
            kl=diag[end]["kl"],
            posterior_scale=diag[end]["posterior_scale"],
            prior_scale=diag[end]["prior_scale"],
        ),
        seconds_per_epoch=rec["seconds"][n] / n if n else None,
    )


def subsample(rec: dict, every: int = 5) -> dict:
    n = len(rec["scores"])
    keep = sorted({*range(0, n, every), n - 1})
    out = dict(epoch=keep, score=[rec["scores"][i] for i in keep])
    for key in rec["diag"][0]:
        if key.endswith("per_dim"):
            continue
        out[key] = [rec["diag"][i][key] for i in keep]
    if "score_per_dim" in rec["diag"][0]:
        out["score_per_dim"] = {
            name: [rec["diag"][i]["score_per_dim"][d] for i in keep]
            for d, name in enumerate(TARGET_NAMES)
        }
    return out


# ------------------------------------------------------------------------------------- ensemble
def ensemble_rounds(data: TensorDictBase, rounds: list[int], seed: int, safety: int) -> list:
    torch.manual_seed(seed)
    ens = GaussianEnsemble(OBS, ACT)
    trainer = EnsembleModelTrainer(ens, max_epochs=safety)  # MBPO: no cap (the safety cap here)
    out = []
    for n in rounds:
        curve: list[list[float]] = []
        orig = ensemble_trainer_module.fit_with_early_stopping

        def fit(module, optimizer, loss_fn, batches, score_fn, **kw):
            def wrapped():
                s = score_fn()
                curve.append([round(float(v), 6) for v in s])
                return s

            return orig(module, optimizer, loss_fn, batches, wrapped, **kw)

        ensemble_trainer_module.fit_with_early_stopping = fit
        try:
            metrics = trainer.train(data[:n])
        finally:
            ensemble_trainer_module.fit_with_early_stopping = orig
        means = [sum(c) / len(c) for c in curve]
        out.append(
            dict(
                transitions=n,
                epochs=metrics["nll_epochs"],
                hit_safety_cap=metrics["nll_epochs"] >= safety,
                would_stop_at_cap_100=min(metrics["nll_epochs"], 100),
                seconds=metrics["seconds"],
                holdout_one_step_mse=metrics["holdout_one_step_mse"],
                holdout_reward_mse=metrics["holdout_reward_mse"],
                holdout_elite_mse=metrics["holdout_elite_mse"],
                holdout_zero_change_mse=metrics["holdout_zero_change_mse"],
                mean_member_score=[means[i] for i in sorted({*range(0, len(means), 5), len(means) - 1})],
                member_scores_last=curve[-1],
            )
        )
        print(
            f"  ensemble {n}: {metrics['nll_epochs']:.0f} epochs, {metrics['seconds']:.0f} s, "
            f"one-step {metrics['holdout_one_step_mse']:.4f}",
            flush=True,
        )
    return out


# ----------------------------------------------------------------------------------------- main
def run_seed(seed: int, rounds: list[int], safety: int, adapt_steps: int) -> dict:
    t0 = time.perf_counter()
    data = collect(max(rounds), seed)
    collect_s = time.perf_counter() - t0
    print(f"seed {seed}: {data.shape[0]} transitions in {collect_s:.0f} s", flush=True)
    torch.manual_seed(seed)
    cvae = CVAE(OBS, ACT)
    trainer = CVAEModelTrainer(cvae, **CVAE_CONFIG)
    out_rounds = []
    for n in rounds:
        with Instrument(cvae, safety) as inst:
            metrics = trainer.train(data[:n])
        rng_after = torch.get_rng_state()
        elbo, distill, nll = (inst.phases[p] for p in ("elbo", "distill", "nll"))
        summary = summarise_elbo(elbo, CVAE_CONFIG["patience"], CVAE_CONFIG["min_improvement"])
        extra = elbo["seconds_total"] - summary["stops"][f"cap_{CAPS[0]}"]["seconds"]
        capped_seconds = metrics["seconds"] - extra - inst.diag_seconds
        after = model_report(cvae, trainer, inst.train, inst.holdout, adapt_steps)
        fixes = remedies(cvae, trainer, inst, adapt_steps)
        torch.set_rng_state(rng_after)  # the next round continues the default chain
        row = dict(
            transitions=n,
            metrics=metrics,
            round_seconds_cap_100_without_diagnostics=capped_seconds,
            elbo=summary,
            elbo_curve=subsample(elbo),
            distill=dict(epochs=metrics["distill_epochs"], curve=subsample(distill, 1)),
            nll=dict(epochs=metrics["nll_epochs"], curve=subsample(nll, 1)),
            finetuned=after,
            remedies=fixes,
        )
        out_rounds.append(row)
        s = summary["stops"]
        print(
            f"  round {n}: elbo {metrics['elbo_epochs']:.0f} (cap {CAPS[1]}: {s[f'cap_{CAPS[1]}']['epochs']}, "
            f"none {s['cap_None']['epochs']}{'+' if s['cap_None']['hit_safety_cap'] else ''}), "
            f"distill {metrics['distill_epochs']:.0f}, nll {metrics['nll_epochs']:.0f}; KL "
            f"{metrics['distill_holdout_prior_kl']:.2f} -> {metrics['holdout_prior_kl']:.0f}; "
            f"one-step {fixes['no_finetune']['evaluate']['one_step_mse']:.4f} -> "
            f"{metrics['holdout_one_step_mse']:.4f}; {time.perf_counter() - t0:.0f} s",
            flush=True,
        )
    return dict(seed=seed, collect_seconds=collect_s, rounds=out_rounds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1])
    parser.add_argument("--rounds", type=int, nargs="+", default=[5000, 10000])
    parser.add_argument("--safety-epochs", type=int, default=300, help="the CVAE's 'no cap'")
    parser.add_argument("--adapt-steps", type=int, default=50)
    parser.add_argument("--ensemble-seeds", type=int, nargs="*", default=[0])
    parser.add_argument("--ensemble-rounds", type=int, nargs="+", default=[5000])
    parser.add_argument("--ensemble-safety-epochs", type=int, default=400)
    parser.add_argument(
        "--update", action="store_true", help="merge into an existing --out (run in parts)"
    )
    parser.add_argument("--quick", action="store_true", help="tiny smoke run, its own output file")
    args = parser.parse_args()
    global CAPS
    torch.set_num_threads(1)
    if args.quick:
        args.seeds, args.rounds, args.safety_epochs, args.adapt_steps = [0], [600, 1000], 8, 5
        args.ensemble_seeds, args.ensemble_rounds, args.ensemble_safety_epochs = [0], [600], 8
        CVAE_CONFIG["max_epochs"] = 4
        CAPS = (4, 6)
    out = args.out or (
        "benchmarks/results/cvae_round_diagnostics" + ("_quick" if args.quick else "") + ".json"
    )
    report: dict[str, Any] = dict(benchmark="cvae_round_diagnostics", seeds={}, ensemble={})
    if args.update and os.path.exists(out):
        with open(out) as f:
            report = json.load(f)
    start = time.perf_counter()
    for seed in args.seeds:
        report["seeds"][str(seed)] = run_seed(seed, args.rounds, args.safety_epochs, args.adapt_steps)
        write_json(report, out)  # after each part, so that a long run keeps what it has
    for seed in args.ensemble_seeds:
        data = collect(max(args.ensemble_rounds), seed)  # the same transitions as the CVAE's
        report["ensemble"][str(seed)] = ensemble_rounds(
            data, args.ensemble_rounds, seed, args.ensemble_safety_epochs
        )
        write_json(report, out)
    report.update(
        settings=dict(
            cvae=CVAE_CONFIG,
            caps=CAPS,
            safety_epochs=args.safety_epochs,
            rounds=args.rounds,
            adapt_steps=args.adapt_steps,
            ensemble_rounds=args.ensemble_rounds,
            ensemble_safety_epochs=args.ensemble_safety_epochs,
            target_names=TARGET_NAMES,
            data="random-policy Hopper-v5, GymEnv + DoubleToFloat, rollouts of 1000 steps, "
            "break_when_any_done=False",
        ),
        machine=machine_info(),
        command="OMP_NUM_THREADS=1 python benchmarks/cvae_round_diagnostics.py",
    )
    report.setdefault("seconds", {})[
        f"seeds={args.seeds},ensemble_seeds={args.ensemble_seeds}"
    ] = time.perf_counter() - start
    write_json(report, out)


if __name__ == "__main__":
    main()
