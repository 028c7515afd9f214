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

    OMP_NUM_THREADS=1 python investigations/cvae_round_diagnostics.py \
        [--seeds 0 1] [--rounds 5000 10000] [--out investigations/results/cvae_round_diagnostics.json]
    OMP_NUM_THREADS=1 python investigations/cvae_round_diagnostics.py --quick  # smoke run, own file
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
from torchrl_cvae.analysis.report import machine_info, write_json
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import DoubleToFloat, GymEnv, TransformedEnv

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
    """Epochs run and best epoch of the rule on ``curve`` (curve[0] = the score before training).

    ``censored``: the curve ended (the fit was not run further) before the rule or ``cap`` stopped
    it, so ``epochs`` is a lower bound."""
    replay = StopReplay(curve[0], patience, min_improvement)
    for epoch, score in enumerate(curve[1:], start=1):
        replay.step(epoch, score)
        if replay.stopped_at is not None or (cap is not None and epoch >= cap):
            return dict(epochs=epoch, best_epoch=replay.best_epoch, best=replay.best, censored=False)
    return dict(
        epochs=len(curve) - 1, best_epoch=replay.best_epoch, best=replay.best, censored=True
    )


# ------------------------------------------------------------------------------ instrumented round
class Instrument:
    """Wraps the trainer module's ``fit_with_early_stopping`` / ``holdout_split`` for one ``train()``."""

    def __init__(self, trainer: CVAEModelTrainer, safety_epochs: int) -> None:
        self.trainer, self.cvae, self.safety_epochs = trainer, trainer.cvae, safety_epochs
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

    def _diag(self, fn, rec):
        t0 = time.perf_counter()
        out = fn()
        elapsed = time.perf_counter() - t0
        self.diag_seconds += elapsed
        rec["diag_seconds"] += elapsed
        return out

    def fit(self, module, optimizer, loss_fn, epoch_batches, score_fn, **kw) -> FitResult:
        phase = kw["desc"].split("/")[-1]
        cap, patience, min_imp = kw["max_epochs"], kw["patience"], kw["min_improvement"]
        rec: dict[str, Any] = dict(scores=[], seconds=[], diag=[], diag_seconds=0.0)
        self.phases[phase] = rec
        start = time.perf_counter()
        if phase == "nll":  # what finetune_nll=False would leave, and where the remedies start
            self.snapshot = dict(
                state=copy.deepcopy(self.cvae.state_dict()),
                trainer=copy.deepcopy(self.trainer.state_dict()),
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
                rec["diag"].append(
                    self._diag(lambda: epoch_diagnostics(self.cvae, self.holdout), rec)
                )
            else:
                rec["diag"].append(
                    self._diag(
                        lambda: dict(
                            (k, v)
                            for k, v in epoch_diagnostics(self.cvae, self.holdout).items()
                            if k in ("kl", "prior_scale", "prior_path_mse", "prior_path_one_step_mse")
                        ),
                        rec,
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

        if phase == "elbo" and self.safety_epochs > cap:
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


CHAINS = (
    "default",
    "no_finetune",
    "finetune_with_kl",
    "finetune_decoder_only",
    "finetune_then_redistill",
)


class NLLWithPriorKL:
    """Eq. 9 plus eq. 8's KL(sg[q] || p): the ``nll_loss`` of the ``finetune_with_kl`` chain.

    Its ``loss_*`` terms are summed by the trainer's fit; ``mse`` (the score) and ``nll`` (for
    ``evaluate``) are eq. 9's."""

    def __init__(self, nll_loss, distill_loss) -> None:
        self.nll_loss, self.distill_loss = nll_loss, distill_loss

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        out = self.nll_loss(td)
        out.update(self.distill_loss(td))
        return out


def chain_trainer(name: str, cvae: CVAE) -> CVAEModelTrainer:
    """The trainer of one chain: configs/model/cvae.yaml, plus the chain's change (no library edit)."""
    trainer = CVAEModelTrainer(cvae, **dict(CVAE_CONFIG, finetune_nll=name != "no_finetune"))
    if name == "finetune_with_kl":
        trainer.nll_loss = NLLWithPriorKL(trainer.nll_loss, trainer.distill_loss)
    elif name == "finetune_decoder_only":
        trainer.nll_optim = torch.optim.Adam(cvae.decoder.parameters(), lr=CVAE_CONFIG["lr"])
    return trainer


def _loss_sum(loss_module):
    return lambda batch: sum(v for k, v in loss_module(batch).items() if k.startswith("loss_"))


def nll_phase(trainer: CVAEModelTrainer, train, holdout) -> dict:
    """The trainer's NLL phase (its ``_fit`` with ``nll_loss`` / ``nll_optim`` / the MSE score)."""
    return run_phase(
        trainer.cvae,
        trainer.nll_optim,
        _loss_sum(trainer.nll_loss),
        train,
        holdout,
        lambda chunk: trainer.nll_loss(chunk)["mse"],
        batch_size=CVAE_CONFIG["batch_size"],
        patience=CVAE_CONFIG["patience"],
        cap=CVAE_CONFIG["max_epochs"],
    )


def redistill_phase(trainer: CVAEModelTrainer, train, holdout) -> dict:
    """Eq. 8 once more after eq. 9, with the trainer's distillation Adam and score."""
    return run_phase(
        trainer.cvae,
        trainer.distill_optim,
        _loss_sum(trainer.distill_loss),
        train,
        holdout,
        lambda chunk: trainer.distill_loss(chunk)["prior_kl"],
        batch_size=CVAE_CONFIG["batch_size"],
        patience=CVAE_CONFIG["patience"],
        cap=CVAE_CONFIG["max_epochs"],
    )


def fork_chain(name: str, inst: Instrument, default_trainer: CVAEModelTrainer, after: dict):
    """A chain's trainer after round 1, which it shares with ``default`` up to the NLL phase.

    ``after`` holds the default chain's state at the end of round 1 (model, trainer, RNG). Returns
    the trainer and the chain's own last phase of round 1 (``None`` for ``no_finetune``)."""
    cvae = CVAE(OBS, ACT)
    trainer = chain_trainer(name, cvae)
    if name == "finetune_then_redistill":  # the default round, then eq. 8 again
        source = after
    else:
        source = dict(state=inst.snapshot["state"], trainer=inst.snapshot["trainer"], rng=inst.snapshot["rng"])
    cvae.load_state_dict(source["state"])
    state = copy.deepcopy(source["trainer"])
    for key in ("elbo_optim", "distill_optim", "nll_optim"):
        if key == "nll_optim" and name == "finetune_decoder_only":
            continue  # its own Adam over the decoder
        getattr(trainer, key).load_state_dict(state[key])
    trainer.rounds, trainer.nonfinite_steps = 1, state["nonfinite_steps"]
    torch.set_rng_state(source["rng"])
    phase = None
    if name in ("finetune_with_kl", "finetune_decoder_only"):
        phase = nll_phase(trainer, inst.train, inst.holdout)
    elif name == "finetune_then_redistill":
        phase = redistill_phase(trainer, inst.train, inst.holdout)
    return trainer, phase


# ------------------------------------------------------------------------------------- analysis
def summarise_elbo(rec: dict, patience: int, min_improvement: float, window: int = 20) -> dict:
    scores = rec["scores"]
    diag = rec["diag"]
    n = len(scores) - 1
    stops = {
        f"cap_{c}": stop_epoch(scores, c, patience, min_improvement) for c in (*CAPS, None)
    }
    diag_per_epoch = rec["diag_seconds"] / len(scores)  # the diagnostics' share of the seconds
    for key in stops:
        epochs = stops[key]["epochs"]
        stops[key]["seconds"] = rec["seconds"][epochs] - diag_per_epoch * (epochs + 1)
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
    # the rule on a trailing 5-epoch mean of the score: does it stop once the epoch-to-epoch
    # noise is averaged out?
    smooth = [sum(scores[max(0, i - 4) : i + 1]) / len(scores[max(0, i - 4) : i + 1]) for i in range(len(scores))]
    smoothed_stops = {
        f"cap_{c}": stop_epoch(smooth, c, patience, min_improvement) for c in (*CAPS, None)
    }
    # which dims carry the score at the end of the capped fit, and its decrease over its 2nd half
    at_cap = diag[end]["score_per_dim"]
    half = max(1, end // 2)
    at_half = diag[half]["score_per_dim"]
    t = len(TARGET_NAMES)
    drop = [a - b for a, b in zip(at_half, at_cap)]
    return dict(
        epochs_recorded=n,
        stops=stops,
        improvements_before_cap=[i for i in improvements if i["epoch"] <= end],
        num_improvements_second_half=sum(1 for i in improvements if half < i["epoch"] <= end),
        smoothed_score_stops=smoothed_stops,
        trend_window=[lo, end],
        trend_relative_change_per_epoch=math.expm1(slope),
        epochs_per_1pct_by_trend=(0.01 / -math.expm1(slope)) if slope < 0 else None,
        noise_relative_std=noise,
        capped_end_epoch=end,
        score_share_at_capped_end={TARGET_NAMES[i]: at_cap[i] / sum(at_cap) for i in range(t)},
        score_drop_window=[half, end],
        score_relative_drop=(sum(at_half) - sum(at_cap)) / sum(at_half),
        score_drop_share={
            TARGET_NAMES[i]: drop[i] / sum(drop) if sum(drop) else None for i in range(t)
        },
        score_per_dim_relative_drop={
            TARGET_NAMES[i]: (at_half[i] - at_cap[i]) / at_half[i] for i in range(t)
        },
        score_per_dim_at={
            str(e): diag[e]["score_per_dim"] for e in sorted({1, 10, 25, 50, end, n}) if e <= n
        },
        # the score (z ~ encoder, CRN) against the same MSE with z = encoder mean / prior mean
        score_vs_paths_at_capped_end=dict(
            score=scores[end],
            posterior_mean_mse=diag[end]["posterior_mean_mse"],
            prior_path_mse=diag[end]["prior_path_mse"],
            kl=diag[end]["kl"],
            posterior_scale=diag[end]["posterior_scale"],
            prior_scale=diag[end]["prior_scale"],
        ),
        seconds_per_epoch=(rec["seconds"][n] - rec["diag_seconds"]) / n if n else None,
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
def _vector_replay(curve: list[list[float]]):
    # fit_with_early_stopping's vector rule: an epoch improves when any member improves by > 1 %
    patience, min_imp = CVAE_CONFIG["patience"], CVAE_CONFIG["min_improvement"]
    best, stale = list(curve[0]), 0
    for epoch, current in enumerate(curve[1:], start=1):
        improved = [(b - c) / max(abs(b), 1e-8) > min_imp for b, c in zip(best, current)]
        if any(improved):
            best = [c if i else b for b, c, i in zip(best, current, improved)]
            stale = 0
        else:
            stale += 1
        yield epoch, any(improved), stale >= patience


def vector_stop(curve: list[list[float]], cap: int | None) -> tuple[int, int]:
    """Epochs and last improving epoch of the ensemble's rule on ``curve``, with ``cap``."""
    last = 0
    for epoch, improved, stop in _vector_replay(curve):
        last = epoch if improved else last
        if stop or (cap is not None and epoch >= cap):
            return epoch, last
    return len(curve) - 1, last


def vector_improvements(curve: list[list[float]]) -> list[int]:
    return [epoch for epoch, improved, _ in _vector_replay(curve) if improved]


def ensemble_rounds(data: TensorDictBase, rounds: list[int], seed: int, safety: int) -> list:
    torch.manual_seed(seed)
    ens = GaussianEnsemble(OBS, ACT)
    trainer = EnsembleModelTrainer(ens, max_epochs=safety)  # MBPO: no cap (the safety cap here)
    out = []
    for n in rounds:
        curve: list[list[float]] = []
        seconds: list[float] = []
        orig = ensemble_trainer_module.fit_with_early_stopping

        def fit(module, optimizer, loss_fn, batches, score_fn, **kw):
            start = time.perf_counter()

            def wrapped():
                s = score_fn()
                curve.append([float(v) for v in s])
                seconds.append(time.perf_counter() - start)
                return s

            return orig(module, optimizer, loss_fn, batches, wrapped, **kw)

        ensemble_trainer_module.fit_with_early_stopping = fit
        try:
            metrics = trainer.train(data[:n])
        finally:
            ensemble_trainer_module.fit_with_early_stopping = orig
        means = [sum(c) / len(c) for c in curve]
        stops = {}
        for cap in (*CAPS, None):
            epochs, best_epoch = vector_stop(curve, cap)
            stops[f"cap_{cap}"] = dict(
                epochs=epochs, last_improving_epoch=best_epoch, seconds=seconds[epochs]
            )
        # the members' improvements (> 1 %) in the 20 epochs before the first cap
        improving = vector_improvements(curve)
        w = min(20, CAPS[0])
        out.append(
            dict(
                transitions=n,
                epochs=metrics["nll_epochs"],
                hit_safety_cap=metrics["nll_epochs"] >= safety,
                stops=stops,
                improving_epochs_before_cap=[e for e in improving if CAPS[0] - w < e <= CAPS[0]],
                mean_score_relative_change_per_epoch_before_cap=(
                    (means[CAPS[0]] / means[CAPS[0] - w]) ** (1 / w) - 1
                    if len(means) > CAPS[0]
                    else None
                ),
                seconds_per_epoch=seconds[-1] / (len(curve) - 1),
                seconds=metrics["seconds"],
                holdout_one_step_mse=metrics["holdout_one_step_mse"],
                holdout_reward_mse=metrics["holdout_reward_mse"],
                holdout_elite_mse=metrics["holdout_elite_mse"],
                holdout_zero_change_mse=metrics["holdout_zero_change_mse"],
                mean_member_score_every_5=[
                    means[i] for i in sorted({*range(0, len(means), 5), len(means) - 1})
                ],
                member_scores=curve,
            )
        )
        print(
            f"  ensemble {n}: {metrics['nll_epochs']:.0f} epochs, {metrics['seconds']:.0f} s, "
            f"one-step {metrics['holdout_one_step_mse']:.4f}",
            flush=True,
        )
    return out


# ----------------------------------------------------------------------------------------- main
def round_row(
    trainer: CVAEModelTrainer,
    inst: Instrument | None,
    metrics: dict | None,
    extra: dict | None,
    train: TensorDictBase,
    holdout: TensorDictBase,
    n: int,
    adapt_steps: int,
    seconds: float,
) -> dict:
    """Everything one chain's round reports (``inst`` / ``metrics``: its own ``train()`` call)."""
    row: dict[str, Any] = dict(transitions=n, round_seconds=seconds)
    if metrics is not None:
        row["metrics"] = metrics
    if inst is not None:
        elbo = inst.phases["elbo"]
        row["elbo"] = summarise_elbo(elbo, CVAE_CONFIG["patience"], CVAE_CONFIG["min_improvement"])
        row["elbo_curve"] = subsample(elbo)
        for phase in ("distill", "nll"):
            if phase in inst.phases:
                rec = inst.phases[phase]
                row[phase] = dict(epochs=rec["epochs_run"], curve=subsample(rec, 1))
    if extra is not None:
        row["own_last_phase"] = extra
    row["report"] = model_report(trainer.cvae, trainer, train, holdout, adapt_steps)
    return row


def capped_seconds(inst: Instrument, metrics: dict) -> float:
    """``train()``'s seconds as the capped round, without the long fit and the diagnostics."""
    elbo = inst.phases["elbo"]
    cap = CVAE_CONFIG["max_epochs"]
    scores_run = len(elbo["scores"]) - 1
    extra = elbo["seconds_total"] - elbo["seconds"][min(cap, scores_run)] if scores_run > cap else 0.0
    return metrics["seconds"] - extra - inst.diag_seconds


def compact(row: dict, chain: str) -> dict:
    """The numbers of the report's tables."""
    rep, m = row["report"], row.get("metrics", {})
    ev, lat = rep["evaluate"], rep["latent"]
    out = dict(
        chain=chain,
        transitions=row["transitions"],
        elbo_epochs=m.get("elbo_epochs"),
        distill_epochs=m.get("distill_epochs"),
        nll_epochs=m.get("nll_epochs"),
        own_last_phase_epochs=row.get("own_last_phase", {}).get("epochs")
        if row.get("own_last_phase")
        else None,
        round_seconds=row["round_seconds"],
        distill_holdout_prior_kl=m.get("distill_holdout_prior_kl"),
        holdout_prior_kl=ev["prior_kl"],
        holdout_elbo=ev["elbo"],
        one_step_mse=ev["one_step_mse"],
        one_step_mse_z_sampled=rep["one_step_mse_z_sampled"],
        zero_change_mse=ev["zero_change_mse"],
        reward_mse=ev["reward_mse"],
        env_nll=ev["env_nll"],
        prior_scale_geomean=lat["prior_scale_geomean"],
        encoder_scale_geomean=lat["encoder_scale_geomean"],
        kl_mean_term=lat["kl_mean_term"],
        kl_var_term=lat["kl_var_term"],
        loc_gap_rms=lat["loc_gap_rms"],
        prior_loc_spread=lat["prior_loc_spread"],
        encoder_loc_spread=lat["encoder_loc_spread"],
        mmd2_mean=rep["mmd"]["mmd2_mean"],
        mmd2_sample=rep["mmd"]["mmd2_sample"],
    )
    if rep["adaptation"]:
        out.update(
            adapt_mmd_first=rep["adaptation"]["mmd_first"],
            adapt_mmd_last=rep["adaptation"]["mmd_last"],
            adapt_one_step_mse_after=rep["adaptation"]["one_step_mse_after"],
        )
    if "elbo" in row:
        stops = row["elbo"]["stops"]
        for key, stop in stops.items():
            out[f"elbo_epochs_{key}"] = stop["epochs"]
            out[f"elbo_best_epoch_{key}"] = stop["best_epoch"]
            out[f"elbo_seconds_{key}"] = stop["seconds"]
            # the round with this cap: the capped round's other phases, this ELBO phase
            out[f"round_seconds_{key}"] = (
                row["round_seconds"] - stops[f"cap_{CAPS[0]}"]["seconds"] + stop["seconds"]
            )
        out["elbo_censored"] = {k: v["censored"] for k, v in row["elbo"]["stops"].items()}
    return out


def run_seed(
    seed: int,
    rounds: list[int],
    chains: list[str],
    long_chains: list[str],
    safety: int,
    adapt_steps: int,
) -> dict:
    t0 = time.perf_counter()
    data = collect(max(rounds), seed)
    collect_s = time.perf_counter() - t0
    print(f"seed {seed}: {data.shape[0]} transitions in {collect_s:.0f} s", flush=True)
    torch.manual_seed(seed)
    trainers = {"default": chain_trainer("default", CVAE(OBS, ACT))}
    rng: dict[str, torch.Tensor] = {}
    rows: dict[str, list] = {c: [] for c in chains}

    def log(chain, row):
        c = compact(row, chain)
        row["compact"] = c
        rows[chain].append(row)
        cen = c.get("elbo_censored", {})
        mark = lambda key: ">=" if cen.get(key) else ""  # noqa: E731
        print(
            f"  {chain:24s} {c['transitions']:>6}: elbo {c['elbo_epochs']} "
            f"(cap {CAPS[1]}: {mark(f'cap_{CAPS[1]}')}{c.get(f'elbo_epochs_cap_{CAPS[1]}')}, none: "
            f"{mark('cap_None')}{c.get('elbo_epochs_cap_None')}) distill {c['distill_epochs']} nll "
            f"{c['nll_epochs']} own {c['own_last_phase_epochs']}; KL "
            f"{c['distill_holdout_prior_kl']} -> {c['holdout_prior_kl']:.4g}; one-step "
            f"{c['one_step_mse']:.5f}; {c['round_seconds']:.0f} s [{time.perf_counter() - t0:.0f} s]",
            flush=True,
        )

    for index, n in enumerate(rounds):
        for chain in chains:
            if index == 0 and chain != "default":
                continue
            trainer = trainers[chain]
            if chain in rng:
                torch.set_rng_state(rng[chain])
            long = safety if (chain in long_chains or (index == 0 and chain == "default")) else 0
            with Instrument(trainer, long) as inst:
                metrics = trainer.train(data[:n])
            seconds = capped_seconds(inst, metrics)
            extra = None
            if chain == "finetune_then_redistill":
                extra = redistill_phase(trainer, inst.train, inst.holdout)
                seconds += extra["seconds"]
            rng[chain] = torch.get_rng_state()
            log(chain, round_row(trainer, inst, metrics, extra, inst.train, inst.holdout, n, adapt_steps, seconds))
            if index == 0:  # the other chains share round 1 up to the NLL phase
                after = dict(
                    state=copy.deepcopy(trainer.cvae.state_dict()),
                    trainer=copy.deepcopy(trainer.state_dict()),
                    rng=rng["default"],
                )
                nll_seconds = inst.phases["nll"]["seconds_total"] - inst.phases["nll"]["diag_seconds"]
                for other in chains:
                    if other == "default":
                        continue
                    trainers[other], phase = fork_chain(other, inst, trainer, after)
                    rng[other] = torch.get_rng_state()
                    shared = seconds - nll_seconds
                    own = 0.0 if phase is None else phase["seconds"]
                    if other == "finetune_then_redistill":
                        shared = seconds  # the whole default round, then eq. 8 again
                    shared_metrics = {
                        k: metrics[k]
                        for k in ("elbo_epochs", "elbo_holdout_best", "distill_epochs", "distill_holdout_prior_kl")
                    }
                    if other in ("finetune_then_redistill",):
                        shared_metrics.update(nll_epochs=metrics["nll_epochs"])
                    elif phase is not None:
                        shared_metrics.update(nll_epochs=float(phase["epochs"]))
                    else:
                        shared_metrics.update(nll_epochs=None)
                    row = round_row(
                        trainers[other], None, shared_metrics, phase, inst.train, inst.holdout, n, adapt_steps, shared + own
                    )
                    row["shared_with_default"] = "round 1 up to the NLL phase" if other != "finetune_then_redistill" else "round 1"
                    log(other, row)
                torch.set_rng_state(rng["default"])
    return dict(seed=seed, collect_seconds=collect_s, chains=rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1])
    parser.add_argument("--rounds", type=int, nargs="+", default=[5000, 10000])
    parser.add_argument("--safety-epochs", type=int, default=300, help="the CVAE's 'no cap'")
    parser.add_argument("--adapt-steps", type=int, default=50)
    parser.add_argument("--chains", nargs="+", default=list(CHAINS), choices=CHAINS)
    parser.add_argument(
        "--long-chains",
        nargs="*",
        default=["default", "no_finetune", "finetune_with_kl"],
        help="chains whose ELBO phase also runs on to --safety-epochs (round 1: default only)",
    )
    parser.add_argument("--ensemble-seeds", type=int, nargs="*", default=[0])
    parser.add_argument("--ensemble-rounds", type=int, nargs="+", default=[5000])
    parser.add_argument("--ensemble-safety-epochs", type=int, default=400)
    parser.add_argument(
        "--update", action="store_true", help="merge into an existing --out (run in parts)"
    )
    parser.add_argument("--quick", action="store_true", help="tiny smoke run, its own output file")
    args = parser.parse_args()
    if "default" not in args.chains:  # the other chains fork from it
        args.chains = ["default", *args.chains]
    global CAPS
    torch.set_num_threads(1)
    if args.quick:
        args.seeds, args.rounds, args.safety_epochs, args.adapt_steps = [0], [600, 1000], 8, 5
        args.ensemble_seeds, args.ensemble_rounds, args.ensemble_safety_epochs = [0], [600], 8
        CVAE_CONFIG["max_epochs"] = 4
        CAPS = (4, 6)
    out = args.out or (
        "investigations/results/cvae_round_diagnostics" + ("_quick" if args.quick else "") + ".json"
    )
    report: dict[str, Any] = dict(benchmark="cvae_round_diagnostics", seeds={}, ensemble={})
    if args.update and os.path.exists(out):
        with open(out) as f:
            report = json.load(f)
    start = time.perf_counter()
    for seed in args.seeds:
        result = run_seed(
            seed, args.rounds, args.chains, args.long_chains, args.safety_epochs, args.adapt_steps
        )
        entry = report["seeds"].setdefault(str(seed), dict(seed=seed, chains={}))
        entry["collect_seconds"] = result["collect_seconds"]
        entry["chains"].update(result["chains"])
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
            chains=args.chains,
            long_chains=args.long_chains,
            adapt_steps=args.adapt_steps,
            ensemble_rounds=args.ensemble_rounds,
            ensemble_safety_epochs=args.ensemble_safety_epochs,
            target_names=TARGET_NAMES,
            data="random-policy Hopper-v5, GymEnv + DoubleToFloat, rollouts of 1000 steps, "
            "break_when_any_done=False",
        ),
        machine=machine_info(),
        command="OMP_NUM_THREADS=1 python investigations/cvae_round_diagnostics.py",
    )
    report.setdefault("seconds", {})[
        f"seeds={args.seeds},ensemble_seeds={args.ensemble_seeds}"
    ] = time.perf_counter() - start
    write_json(report, out)


if __name__ == "__main__":
    main()
