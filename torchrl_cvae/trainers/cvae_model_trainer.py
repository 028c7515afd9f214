"""One model-training round of the CVAE (docs/method.md): normalisers, ELBO, distillation, NLL."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_cvae._keys import PREDICTED_OBSERVATION, PREDICTED_REWARD
from torchrl_cvae.modules.cvae import CVAE
from torchrl_cvae.objectives import ELBOLoss, PriorDistillationLoss, WorldModelNLLLoss
from torchrl_cvae.trainers._checks import check_transitions
from torchrl_cvae.trainers.early_stopping import (
    fit_with_early_stopping,
    holdout_score,
    holdout_split,
)
from torchrl_cvae.trainers.total_loss import TotalLoss

#: The keys of :meth:`CVAEModelTrainer.evaluate`.
EVALUATE_KEYS = (
    "elbo",
    "prior_kl",
    "env_nll",
    "one_step_mse",
    "zero_change_mse",
    "reward_mse",
    "constant_reward_mse",
)


class CVAEModelTrainer:
    """Trains a :class:`~torchrl_cvae.modules.CVAE` on a buffer of real transitions, round after round.

    :meth:`train` runs docs/method.md §4 steps 1-4 on all real data so far:

    1. refit the normalisers; split off a hold-out set (``holdout_ratio`` of the data, at most
       ``max_holdout`` transitions);
    2. ELBO training (eq. 7) of encoder, prior and decoder;
    3. prior distillation (eq. 8), prior only;
    4. NLL fine-tuning (eq. 9) of prior and decoder (``finetune_nll``).

    Each phase stops when its hold-out score has not improved by more than ``min_improvement``
    (relative) for ``patience`` epochs, or after ``max_epochs``, and keeps the best hold-out weights
    (MBPO's rule). The score is the decoder-mean MSE of the standardised targets, as in MBPO
    (``early_stopping_metric="mse"``), or the phase's own loss (``"loss"``: −ELBO, env NLL); the
    distillation phase always scores the prior KL. The NLL score mostly tracks the easy, near-
    deterministic state dimensions and stops before the reward is learnt; the MSE weighs every
    standardised dimension alike.
    Step 5, MMD adaptation (eq. 10), is :class:`~torchrl_cvae.trainers.MMDAdapter`'s.
    Weights and optimiser states persist between rounds; nothing is reset.

    Args:
        cvae: the model to train (in place).

    Keyword Args:
        lr: Adam learning rate of the three phases. Default: ``1e-3``.
        weight_decay: Adam weight decay. Default: ``0``.
        batch_size: minibatch size. Default: ``256``.
        holdout_ratio / max_holdout: the hold-out split. Default: ``0.2`` / ``5000``.
        max_epochs: cap on the epochs of each phase. Default: ``200``.
        patience / min_improvement: early stopping. Default: ``5`` / ``0.01``.
        distill / finetune_nll: run steps 3 / 4. Default: ``True`` / ``True``.
        kl_coeff, num_samples, bound_coeff: passed to the losses.
        early_stopping_metric: ``"mse"`` (default) or ``"loss"``, see above.
        compile: ``torch.compile`` each phase's training loss (:class:`~torchrl_cvae.trainers.
            TotalLoss`; ``True`` or a dict of kwargs). Faster epochs after tens of seconds of
            compiling per phase and process; the hold-out scores stay eager. Default: ``False``.
        progress: show a tqdm bar per phase. Default: ``False``.

    Examples:
        >>> from tensordict import TensorDict
        >>> cvae = CVAE(2, 1, encoder_cells=(16,), prior_cells=(16,), decoder_cells=(16,))
        >>> s, a = torch.randn(300, 2), torch.randn(300, 1)
        >>> data = TensorDict(observation=s, action=a, next=TensorDict(
        ...     observation=s + 0.1 * a, reward=s[:, :1], batch_size=[300]), batch_size=[300])
        >>> metrics = CVAEModelTrainer(cvae, max_epochs=3).train(data)
        >>> [k for k in metrics if k.endswith("epochs")]
        ['elbo_epochs', 'distill_epochs', 'nll_epochs']
    """

    def __init__(
        self,
        cvae: CVAE,
        *,
        lr: float = 1e-3,
        weight_decay: float = 0.0,
        batch_size: int = 256,
        holdout_ratio: float = 0.2,
        max_holdout: int = 5000,
        max_epochs: int = 200,
        patience: int = 5,
        min_improvement: float = 0.01,
        distill: bool = True,
        finetune_nll: bool = True,
        kl_coeff: float = 1.0,
        num_samples: int = 1,
        bound_coeff: float = 0.01,
        early_stopping_metric: str = "mse",
        compile: bool | dict[str, Any] = False,
        progress: bool = False,
    ) -> None:
        if early_stopping_metric not in ("mse", "loss"):
            raise ValueError(
                f"early_stopping_metric must be 'mse' or 'loss', got {early_stopping_metric!r}."
            )
        if not 0.0 < holdout_ratio < 1.0:
            raise ValueError(f"holdout_ratio must be in (0, 1), got {holdout_ratio}.")
        if max_holdout < 2:  # the hold-out metrics need two transitions
            raise ValueError(f"max_holdout must be >= 2, got {max_holdout}.")
        for name, value in dict(
            batch_size=batch_size, max_epochs=max_epochs, patience=patience
        ).items():
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}.")
        self.cvae = cvae
        self.batch_size, self.holdout_ratio, self.max_holdout = (
            batch_size,
            holdout_ratio,
            max_holdout,
        )
        self.max_epochs, self.patience, self.min_improvement = max_epochs, patience, min_improvement
        self.distill, self.finetune_nll, self.progress = distill, finetune_nll, progress
        self.early_stopping_metric = early_stopping_metric

        self.elbo_loss = ELBOLoss(
            cvae, kl_coeff=kl_coeff, num_samples=num_samples, bound_coeff=bound_coeff
        )
        self.distill_loss = PriorDistillationLoss(cvae)
        self.nll_loss = WorldModelNLLLoss(cvae, num_samples=num_samples, bound_coeff=bound_coeff)
        #: The loss each phase takes its gradient steps on, by phase name.
        self.phase_losses = {
            phase: TotalLoss(loss, compile=compile, what=f"the CVAE's {phase} loss")
            for phase, loss in (
                ("elbo", self.elbo_loss),
                ("distill", self.distill_loss),
                ("nll", self.nll_loss),
            )
        }
        # fused: one kernel per step instead of several per parameter tensor (the CVAE has ~30)
        adam = dict(lr=lr, weight_decay=weight_decay, fused=True)
        self.elbo_optim = torch.optim.Adam(cvae.parameters(), **adam)
        self.distill_optim = torch.optim.Adam(cvae.prior.parameters(), **adam)
        self.nll_optim = torch.optim.Adam(
            [*cvae.prior.parameters(), *cvae.decoder.parameters()], **adam
        )
        self.rounds = 0
        self.nonfinite_steps = 0  # optimiser steps skipped for a non-finite loss, all rounds

    # ------------------------------------------------------------------------------ public API
    @property
    def metric_keys(self) -> tuple[str, ...]:
        """The keys of the dict :meth:`train` returns."""
        phases = [("elbo_epochs", "elbo_holdout_best")]
        if self.distill:
            phases.append(("distill_epochs", "distill_holdout_prior_kl"))
        if self.finetune_nll:
            phases.append(("nll_epochs", "nll_holdout_best"))
        return (
            *(key for phase in phases for key in phase),
            *(f"holdout_{k}" for k in EVALUATE_KEYS),
            "num_train",
            "num_holdout",
            "nonfinite_steps",
            "seconds",
        )

    def train(self, data: TensorDictBase) -> dict[str, float]:
        """Run one model-training round on ``data`` (all real transitions, batch ``[N]``).

        Every input's dtype (the model's, float32), shape and finiteness is checked before anything
        changes: wrong data raises ``ValueError`` and leaves model and trainer as they were.
        """
        start = time.perf_counter()
        data = self._check_data(data, "train")
        train, holdout = holdout_split(data, self.holdout_ratio, self.max_holdout, where="train")
        self.cvae.fit_normalizers(train)

        mse = self.early_stopping_metric == "mse"
        metrics: dict[str, float] = {}
        metrics["elbo_epochs"], metrics["elbo_holdout_best"] = self._fit(
            self.elbo_loss,
            self.elbo_optim,
            train,
            holdout,
            (lambda out: out["mse"]) if mse else (lambda out: out["nll"] + out["kl"]),
            "elbo",
        )
        if self.distill:
            # The prior-KL after distillation is the paper's Fig. 11(b) curve.
            metrics["distill_epochs"], metrics["distill_holdout_prior_kl"] = self._fit(
                self.distill_loss,
                self.distill_optim,
                train,
                holdout,
                lambda out: out["prior_kl"],
                "distill",
            )
        if self.finetune_nll:
            metrics["nll_epochs"], metrics["nll_holdout_best"] = self._fit(
                self.nll_loss,
                self.nll_optim,
                train,
                holdout,
                (lambda out: out["mse"]) if mse else (lambda out: out["nll"]),
                "nll",
            )
        metrics.update({f"holdout_{k}": v for k, v in self.evaluate(holdout).items()})
        self.rounds += 1
        metrics.update(
            num_train=float(train.shape[0]),
            num_holdout=float(holdout.shape[0]),
            nonfinite_steps=float(self.nonfinite_steps),
            seconds=time.perf_counter() - start,
        )
        return metrics

    @torch.no_grad()
    def evaluate(self, data: TensorDictBase) -> dict[str, float]:
        """Hold-out style metrics on ``data``: ELBO, prior KL, env NLL, one-step MSEs (real units).

        ``one_step_mse`` is the environment model's (prior mean → decoder mean) squared error of
        s_{t+1}, averaged over transitions and dimensions; ``zero_change_mse`` is the same for the
        predictor s_{t+1} = s_t, the baseline a useful model must beat. ``reward_mse`` and
        ``constant_reward_mse`` (the reward's variance: the best constant predictor) are the same
        pair for r.
        """
        data = self._check_data(data, "evaluate")
        elbo = self._mean_over(data, self.elbo_loss, "elbo")
        prior_kl = self._mean_over(data, self.distill_loss, "prior_kl")
        nll = self._mean_over(data, self.nll_loss, "nll")
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            pred = self.cvae.step_module(
                data.select(self.cvae.observation_key, self.cvae.action_key)
            )
        next_obs = data.get(self.cvae.next_observation_key)
        obs = data.get(self.cvae.observation_key)
        reward = data.get(self.cvae.reward_key)
        return dict(
            elbo=elbo,
            prior_kl=prior_kl,
            env_nll=nll,
            one_step_mse=(pred.get(PREDICTED_OBSERVATION) - next_obs).pow(2).mean().item(),
            zero_change_mse=(obs - next_obs).pow(2).mean().item(),
            reward_mse=(pred.get(PREDICTED_REWARD) - reward).pow(2).mean().item(),
            constant_reward_mse=reward.var(unbiased=False).item(),
        )

    def state_dict(self) -> dict:
        """Optimiser states and the round counter (the CVAE's weights are in ``cvae.state_dict()``)."""
        return dict(
            rounds=self.rounds,
            nonfinite_steps=self.nonfinite_steps,
            elbo_optim=self.elbo_optim.state_dict(),
            distill_optim=self.distill_optim.state_dict(),
            nll_optim=self.nll_optim.state_dict(),
        )

    def load_state_dict(self, state: dict) -> None:
        self.rounds = state["rounds"]
        self.nonfinite_steps = state["nonfinite_steps"]
        for name in ("elbo_optim", "distill_optim", "nll_optim"):
            getattr(self, name).load_state_dict(state[name])

    # -------------------------------------------------------------------------------- internals
    def _check_data(
        self,
        data: TensorDictBase,
        method: str,
        *,
        argument: str | None = None,
        with_targets: bool = True,
    ) -> TensorDictBase:
        # Everything is checked before the caller changes any state (normalisers, weights, Adam):
        # a failure inside torch would leave the model half-updated.
        where = f"CVAEModelTrainer.{method}"
        if argument is not None:
            where = f"{where}, argument {argument!r}"
        return check_transitions(data, self.cvae, where, with_targets=with_targets)

    def _fit(
        self,
        loss_module,
        optimizer: torch.optim.Optimizer,
        train: TensorDictBase,
        holdout: TensorDictBase,
        holdout_metric: Callable[[TensorDictBase], torch.Tensor],
        phase: str,
    ) -> tuple[float, float]:
        # MBPO's early stopping, shared with the ensemble trainer (trainers/early_stopping.py).
        result = fit_with_early_stopping(
            self.cvae,
            optimizer,
            self.phase_losses[phase],
            lambda: (
                train[index]
                for index in torch.randperm(train.shape[0], device=train.device).split(
                    self.batch_size
                )
            ),
            lambda: self._holdout(loss_module, holdout, holdout_metric),
            max_epochs=self.max_epochs,
            patience=self.patience,
            min_improvement=self.min_improvement,
            progress=self.progress,
            desc=f"model/{phase}",
        )
        self.nonfinite_steps += result.nonfinite_steps
        return float(result.epochs), result.best

    def _holdout(self, loss_module, holdout: TensorDictBase, metric) -> float:
        # The losses sample z: holdout_score evaluates with the same noise every epoch (common
        # random numbers), so early stopping compares weights, not draws, and the caller's RNG
        # stream is untouched.
        return holdout_score(lambda chunk: metric(loss_module(chunk)), holdout)

    def _mean_over(self, data: TensorDictBase, loss_module, key: str) -> float:
        return self._holdout(loss_module, data, lambda out: out[key])
