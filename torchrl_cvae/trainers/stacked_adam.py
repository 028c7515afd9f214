"""Adam over parameters stacked along a leading seed dim, with a step count per seed."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch.optim.adam import adam as torch_adam  # torch's functional Adam (in its __all__)

__all__ = ["StackedAdam"]


def _adam_step(tensors: dict[str, list[torch.Tensor]], group: dict[str, Any]) -> None:
    """One step of torch's own Adam arithmetic (``torch.optim.adam.adam``, its functional API).

    The one place that calls it: the fused/foreach/for-loop kernel is the one ``group`` names,
    so a seed's update is elementwise that of its own ``torch.optim.Adam`` (bit for bit when the
    gradients are). A changed signature fails here, at the first step.
    """
    torch_adam(
        tensors["params"],
        tensors["grads"],
        tensors["exp_avgs"],
        tensors["exp_avg_sqs"],
        [],
        tensors["steps"],
        foreach=group["foreach"],
        fused=group["fused"],
        capturable=group["capturable"],
        differentiable=False,
        amsgrad=False,
        beta1=group["betas"][0],
        beta2=group["betas"][1],
        lr=group["lr"],
        weight_decay=group["weight_decay"],
        eps=group["eps"],
        maximize=group["maximize"],
    )


class StackedAdam:
    """S independent Adams over ``[S, ...]`` parameters: a masked step, a step count per seed.

    Each parameter group holds stacked leaf tensors whose row ``i`` is seed ``i``'s parameter.
    :meth:`step` updates only the seeds of ``mask``; the others' rows, moments and step counts do
    not move. The arithmetic is torch's Adam (:func:`_adam_step` runs it on the rows ``[i]``, views
    into the stacked tensors), with the group's ``lr``, ``betas``, ``eps``, ``weight_decay``,
    ``maximize`` and ``fused``/``foreach`` choice, so seed ``i`` follows exactly the Adam it
    would have alone. AMSGrad is not supported.

    Args:
        param_groups: dicts with ``"params"`` (stacked leaf tensors) and the Adam hyper-parameters
            of a ``torch.optim.Adam`` param group.
        num_seeds: S, the leading dim of every parameter.

    Examples:
        >>> import torch
        >>> w = torch.zeros(2, 3, requires_grad=True)  # two seeds of a 3-vector
        >>> opt = StackedAdam([{"params": [w], "lr": 0.1, "betas": (0.9, 0.999), "eps": 1e-8,
        ...     "weight_decay": 0.0, "maximize": False, "foreach": None, "fused": None,
        ...     "capturable": False}], num_seeds=2)
        >>> w.grad = torch.ones(2, 3)
        >>> opt.step(torch.tensor([True, False]))
        >>> w.detach()[:, 0], opt.steps(0)
        (tensor([-0.1000,  0.0000]), tensor([1., 0.]))
    """

    def __init__(self, param_groups: Sequence[dict[str, Any]], num_seeds: int) -> None:
        self.num_seeds = int(num_seeds)
        self.param_groups = [dict(group) for group in param_groups]
        self.state: list[dict[str, list[torch.Tensor]]] = []
        for group in self.param_groups:
            if group.get("amsgrad", False):
                raise ValueError("StackedAdam does not support amsgrad=True.")
            params = list(group["params"])
            if any(p.shape[:1] != (self.num_seeds,) for p in params):
                raise ValueError(f"every stacked parameter must have a leading dim {num_seeds}.")
            group["params"] = params
            # torch's Adam keeps `step` on the parameter's device when fused or capturable, else
            # on the CPU; the same here, so that the kernel it picks accepts them
            on_device = bool(group["fused"]) or bool(group["capturable"])
            self.state.append(
                {
                    "exp_avg": [torch.zeros_like(p, memory_format=torch.contiguous_format)
                                for p in params],
                    "exp_avg_sq": [torch.zeros_like(p, memory_format=torch.contiguous_format)
                                   for p in params],
                    # one count per (parameter, seed): the kernels add 1 to every step tensor
                    # they get, so the seeds of one parameter cannot share one
                    "step": [torch.zeros(self.num_seeds, dtype=torch.float32,
                                         device=p.device if on_device else "cpu")
                             for p in params],
                }
            )

    def steps(self, group: int) -> torch.Tensor:
        """Seed-wise step counts of ``group`` (its first parameter's; all are equal)."""
        return self.state[group]["step"][0].clone()

    def zero_grad(self) -> None:
        """Set every gradient to ``None``."""
        for group in self.param_groups:
            for p in group["params"]:
                p.grad = None

    @torch.no_grad()
    def step(self, mask: torch.Tensor | Sequence[bool]) -> None:
        """One Adam step for the seeds where ``mask`` (``[S]`` bool) is true; none elsewhere."""
        seeds = [i for i, on in enumerate(torch.as_tensor(mask).tolist()) if on]
        if not seeds:
            return
        for group, state in zip(self.param_groups, self.state):
            rows: dict[str, list[torch.Tensor]] = {
                "params": [], "grads": [], "exp_avgs": [], "exp_avg_sqs": [], "steps": []
            }
            for k, p in enumerate(group["params"]):
                if p.grad is None:
                    continue
                for i in seeds:
                    rows["params"].append(p[i])
                    rows["grads"].append(p.grad[i])
                    rows["exp_avgs"].append(state["exp_avg"][k][i])
                    rows["exp_avg_sqs"].append(state["exp_avg_sq"][k][i])
                    rows["steps"].append(state["step"][k][i])
            if rows["params"]:
                _adam_step(rows, group)
