"""One model-training round of MBPO's ensemble: bootstrap, NLL, early stopping, elites."""

from __future__ import annotations

import time
from typing import Any

import torch
from tensordict import TensorDictBase

from torchrl_cvae.modules.ensemble import GaussianEnsemble
from torchrl_cvae.objectives.ensemble_nll import EnsembleNLLLoss
from torchrl_cvae.objectives.functional import gaussian_nll
from torchrl_cvae.trainers._checks import check_transitions
from torchrl_cvae.trainers.early_stopping import (
    BASELINES,
    fit_with_early_stopping,
    holdout_score,
    holdout_split,
)
from torchrl_cvae.trainers.total_loss import TotalLoss

# Columns of the per-member statistics (see _member_stats).
_MSE, _NLL, _OBS_MSE, _REWARD_MSE = range(4)


class EnsembleModelTrainer:
    """Trains a :class:`~torchrl_cvae.modules.GaussianEnsemble` on all real data, round after round.

    :meth:`train` is MBPO's model-training step (Janner et al. 2019, arXiv:1906.08253; the
    probabilistic ensemble of Chua et al. 2018, arXiv:1805.12114):

    1. check the data, split off a hold-out set (``holdout_ratio`` of it, at most ``max_holdout``),
       refit the normalisers on the rest;
    2. draw each member's bootstrap resample (``N`` row indices with replacement) once for the
       round; every epoch visits each member's resample in a fresh order, in batches of
       ``batch_size`` rows per member, all members in one batched pass;
    3. minimise :class:`~torchrl_cvae.objectives.EnsembleNLLLoss` (Gaussian NLL + bound penalty +
       per-layer weight decay) with Adam, with MBPO's early stopping on the per-member hold-out MSE
       of the standardised targets
       (:func:`~torchrl_cvae.trainers.early_stopping.fit_with_early_stopping`: an epoch in which
       any member improves by more than ``min_improvement`` resets the patience; the whole
       ensemble at the last such epoch is restored; as in MBPO the first epoch always counts as
       an improvement, so a round keeps at least one epoch of training);
    4. re-score the restored members on the hold-out set and make the ``num_elites`` with the
       lowest MSE the elites.

    Weights and the optimiser state persist between rounds; nothing is reset.

    Args:
        ensemble: the model to train (in place).

    Keyword Args:
        lr: Adam learning rate. Default: ``1e-3``.
        batch_size: rows per member per step. Default: ``256``.
        holdout_ratio / max_holdout: the hold-out split. Default: ``0.2`` / ``5000``.
        max_epochs: epoch cap, or ``None`` for none (MBPO). Default: ``200``.
        patience / min_improvement: early stopping. Default: ``5`` / ``0.01``.
        early_stopping_baseline: what the first epoch's hold-out score is compared with:
            ``"first_epoch"`` (MBPO: every member's best starts at infinity, so the first epoch
            always improves) or ``"before_training"`` (the score of the weights the round starts
            from; a round that does not beat it by ``min_improvement`` restores them and keeps
            none of its training, which left MBPO's Reacher seed 4 on a plateau for all its
            rounds: ``investigations/ensemble_early_stopping.py``; the rule of the runs made
            before this option). Default: ``"first_epoch"``.
        bound_coeff: weight of the log-variance bound penalty. Default: ``0.01``.
        weight_decay_coeff: multiplier of the ensemble's per-layer decays. Default: ``1.0``.
        bootstrap: resample each member's data (``False``: every member sees all rows). Default:
            ``True``.
        compile: ``torch.compile`` the training loss (:class:`~torchrl_cvae.trainers.TotalLoss`;
            ``True`` or a dict of kwargs). Unlike the CVAE's, the ensemble's batched matmuls
            gain nothing from it on CPU (``benchmarks/world_model_efficiency.py``). Default:
            ``False``.
        progress: show a tqdm bar. Default: ``False``.

    Examples:
        >>> from tensordict import TensorDict
        >>> ens = GaussianEnsemble(2, 1, num_members=3, num_elites=2, num_cells=(16,),
        ...                        weight_decays=(1e-4, 1e-4))
        >>> s, a = torch.randn(300, 2), torch.randn(300, 1)
        >>> data = TensorDict(observation=s, action=a, next=TensorDict(
        ...     observation=s + 0.1 * a, reward=s[:, :1], batch_size=[300]), batch_size=[300])
        >>> metrics = EnsembleModelTrainer(ens, max_epochs=3).train(data)
        >>> metrics["nll_epochs"], ens.elites.shape
        (3.0, torch.Size([2]))
    """

    def __init__(
        self,
        ensemble: GaussianEnsemble,
        *,
        lr: float = 1e-3,
        batch_size: int = 256,
        holdout_ratio: float = 0.2,
        max_holdout: int = 5000,
        max_epochs: int | None = 200,
        patience: int = 5,
        min_improvement: float = 0.01,
        early_stopping_baseline: str = "first_epoch",
        bound_coeff: float = 0.01,
        weight_decay_coeff: float = 1.0,
        bootstrap: bool = True,
        compile: bool | dict[str, Any] = False,
        progress: bool = False,
    ) -> None:
        if not isinstance(ensemble, GaussianEnsemble):
            raise TypeError(
                f"EnsembleModelTrainer expects a GaussianEnsemble, got {type(ensemble).__name__}."
            )
        if not 0.0 < holdout_ratio < 1.0:
            raise ValueError(f"holdout_ratio must be in (0, 1), got {holdout_ratio}.")
        if max_holdout < 2:
            raise ValueError(f"max_holdout must be >= 2, got {max_holdout}.")
        if max_epochs is not None and max_epochs < 1:
            raise ValueError(f"max_epochs must be >= 1 or None, got {max_epochs}.")
        if early_stopping_baseline not in BASELINES:
            raise ValueError(
                f"early_stopping_baseline must be one of {BASELINES}, got "
                f"{early_stopping_baseline!r}."
            )
        for name, value in dict(batch_size=batch_size, patience=patience).items():
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}.")
        self.ensemble = ensemble
        self.batch_size, self.holdout_ratio, self.max_holdout = (
            batch_size,
            holdout_ratio,
            max_holdout,
        )
        self.max_epochs, self.patience, self.min_improvement = max_epochs, patience, min_improvement
        self.early_stopping_baseline = early_stopping_baseline
        self.bootstrap, self.progress = bootstrap, progress
        self.loss = EnsembleNLLLoss(
            ensemble, bound_coeff=bound_coeff, weight_decay_coeff=weight_decay_coeff
        )
        #: The loss the gradient steps are taken on.
        self.total_loss = TotalLoss(self.loss, compile=compile, what="the ensemble's NLL loss")
        self.optim = torch.optim.Adam(ensemble.parameters(), lr=lr, fused=True)
        self.rounds = 0
        self.nonfinite_steps = 0  # optimiser steps skipped for a non-finite loss, all rounds
        #: ``[E, N_train]`` row indices of each member's resample in the latest round.
        self.bootstrap_indices: torch.Tensor | None = None

    # ------------------------------------------------------------------------------ public API
    def train(self, data: TensorDictBase) -> dict[str, float]:
        """Run one model-training round on ``data`` (all real transitions, batch ``[N]``).

        The data's dtype (the model's, float32), shapes and finiteness are checked before anything
        changes: wrong data raises and leaves model and trainer as they were.
        """
        start = time.perf_counter()
        ens = self.ensemble
        data = check_transitions(data, ens, "EnsembleModelTrainer.train")
        train, holdout = holdout_split(data, self.holdout_ratio, self.max_holdout, where="train")
        ens.fit_normalizers(train)
        n_train, device = train.shape[0], train.device
        if self.bootstrap:
            self.bootstrap_indices = torch.randint(
                n_train, (ens.num_members, n_train), device=device
            )
        else:
            self.bootstrap_indices = torch.arange(n_train, device=device).expand(
                ens.num_members, n_train
            )

        result = fit_with_early_stopping(
            ens,
            self.optim,
            self.total_loss,
            lambda: (train[index] for index in self._epoch_indices()),
            lambda: holdout_score(lambda chunk: self.loss(chunk)["mse_per_member"], holdout),
            max_epochs=self.max_epochs,
            patience=self.patience,
            min_improvement=self.min_improvement,
            baseline=self.early_stopping_baseline,
            progress=self.progress,
            desc="model/ensemble",
        )
        self.nonfinite_steps += result.nonfinite_steps
        stats = self._member_stats(holdout)
        ens.set_elites(stats[:, _MSE].argsort()[: ens.num_elites])
        metrics: dict[str, float] = dict(
            nll_epochs=float(result.epochs), nll_holdout_best=float(result.best.mean())
        )
        metrics.update({f"holdout_{k}": v for k, v in self._metrics(holdout, stats).items()})
        self.rounds += 1
        metrics.update(
            num_train=float(n_train),
            num_holdout=float(holdout.shape[0]),
            nonfinite_steps=float(self.nonfinite_steps),
            seconds=time.perf_counter() - start,
        )
        return metrics

    @property
    def metric_keys(self) -> tuple[str, ...]:
        """The keys of the dict :meth:`train` returns."""
        evaluated = (
            "env_nll",
            "one_step_mse",
            "zero_change_mse",
            "reward_mse",
            "constant_reward_mse",
            "elite_mse",
            *(f"mse_member_{e}" for e in range(self.ensemble.num_members)),
        )
        return (
            "nll_epochs",
            "nll_holdout_best",
            *(f"holdout_{k}" for k in evaluated),
            "num_train",
            "num_holdout",
            "nonfinite_steps",
            "seconds",
        )

    @torch.no_grad()
    def evaluate(self, data: TensorDictBase) -> dict[str, float]:
        """Hold-out style metrics on ``data``, named as the CVAE trainer's where they match.

        ``one_step_mse`` / ``reward_mse``: squared error of s_{t+1} / r of the drawn member's mean
        (real units), averaged over the elites (the expected error of a ``DETERMINISTIC`` step);
        ``zero_change_mse`` and ``constant_reward_mse`` are the baselines of the CVAE trainer;
        ``env_nll``: Gaussian NLL of the standardised (Δs, r), summed over dims, averaged over the
        elites (the CVAE's ``env_nll`` in the same units); ``elite_mse`` and ``mse_member_<e>``: the
        standardised MSE of the elites (mean) and of each member (elite selection's score).
        """
        data = check_transitions(data, self.ensemble, "EnsembleModelTrainer.evaluate")
        return self._metrics(data, self._member_stats(data))

    def state_dict(self) -> dict:
        """Optimiser state and counters (the ensemble's weights and elites: its state dict)."""
        return dict(
            rounds=self.rounds, nonfinite_steps=self.nonfinite_steps, optim=self.optim.state_dict()
        )

    def load_state_dict(self, state: dict) -> None:
        self.rounds = state["rounds"]
        self.nonfinite_steps = state["nonfinite_steps"]
        self.optim.load_state_dict(state["optim"])

    # -------------------------------------------------------------------------------- internals
    def _epoch_indices(self) -> tuple[torch.Tensor, ...]:
        # Each member's resample in a fresh random order, cut into [E, batch_size] index blocks.
        boot = self.bootstrap_indices
        order = torch.rand(boot.shape, device=boot.device).argsort(dim=1)
        return boot.gather(1, order).split(self.batch_size, dim=1)

    def _member_stats(self, data: TensorDictBase) -> torch.Tensor:
        # [E, 4] per-member means over rows: standardised MSE, NLL, next-state MSE, reward MSE.
        ens = self.ensemble

        def stats(chunk: TensorDictBase) -> torch.Tensor:
            obs, action = chunk.get(ens.observation_key), chunk.get(ens.action_key)
            next_obs, reward = chunk.get(ens.next_observation_key), chunk.get(ens.reward_key)
            target = ens.target(obs, next_obs, reward)
            loc, log_var = ens(ens.condition(obs, action).expand(ens.num_members, -1, -1))
            real = ens.target_normalizer.denormalize(loc)
            return torch.stack(
                [
                    (loc - target).pow(2).mean((1, 2)),
                    gaussian_nll(target, loc, torch.exp(0.5 * log_var)).mean(1),
                    (obs + real[..., :-1] - next_obs).pow(2).mean((1, 2)),
                    (real[..., -1:] - reward).pow(2).mean((1, 2)),
                ],
                dim=1,
            )

        return holdout_score(stats, data).reshape(ens.num_members, 4)

    def _metrics(self, data: TensorDictBase, stats: torch.Tensor) -> dict[str, float]:
        ens = self.ensemble
        elite = stats[ens.elites.cpu()]
        obs, next_obs = data.get(ens.observation_key), data.get(ens.next_observation_key)
        reward = data.get(ens.reward_key)
        metrics = dict(
            env_nll=float(elite[:, _NLL].mean()),
            one_step_mse=float(elite[:, _OBS_MSE].mean()),
            zero_change_mse=(obs - next_obs).pow(2).mean().item(),
            reward_mse=float(elite[:, _REWARD_MSE].mean()),
            constant_reward_mse=reward.var(unbiased=False).item(),
            elite_mse=float(elite[:, _MSE].mean()),
        )
        metrics.update({f"mse_member_{e}": float(v) for e, v in enumerate(stats[:, _MSE])})
        return metrics
