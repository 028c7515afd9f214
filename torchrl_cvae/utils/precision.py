"""Mixed precision: the matmuls of a phase in bfloat16, everything else in float32.

Under ``precision="bf16"`` a phase runs inside ``torch.autocast(device_type, torch.bfloat16)``:
linear layers, ``addmm`` and ``baddbmm`` compute in bfloat16 (4x the float32 matmul rate on a
CPU with AVX-512 BF16, and the usual training precision on a GPU). The networks hand float32 on
at their outputs (:func:`float32_outputs`, and the fused critics' and the ensemble's own heads),
so what bfloat16's 8-bit mantissa would spoil stays float32: the TD targets and Q values,
log-probabilities and entropies, means and (log-)variances of the Gaussian heads and their
bounds, distances of the MMD kernel, and every loss reduction. The weights, their gradients and
the optimiser states are float32 throughout: autocast casts copies of the weights for each
matmul, so a checkpoint holds float32 weights.
"""

from __future__ import annotations

import contextlib
import warnings

import torch
from torch import nn

PRECISIONS = ("fp32", "bf16")
"""The values of the pipeline's ``precision``: float32 throughout, or bfloat16 matmuls."""


def autocast(precision: str, device: torch.device | str) -> contextlib.AbstractContextManager:
    """The context of a phase at ``precision``: autocast to bfloat16, or nothing for fp32.

    Example:
        >>> with autocast("bf16", "cpu"):
        ...     (torch.ones(2, 3) @ torch.ones(3, 4)).dtype
        torch.bfloat16
        >>> with autocast("fp32", "cpu"):
        ...     (torch.ones(2, 3) @ torch.ones(3, 4)).dtype
        torch.float32
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}.")
    if precision == "fp32":
        return contextlib.nullcontext()
    # No cast cache: autocast keeps the bfloat16 copy of a weight for the whole region, and a
    # phase's region spans many optimiser steps (a model-training round, G updates per env
    # step), whose forward passes would then all use the weights of the first step.
    return torch.autocast(torch.device(device).type, dtype=torch.bfloat16, cache_enabled=False)


def cpu_multiplies_bf16() -> bool:
    """Whether this CPU multiplies bfloat16 in hardware: AVX-512 BF16 or AMX.

    Without either, CPU autocast emulates the bfloat16 matmuls, and ``precision="bf16"`` runs
    several times slower than float32 instead of faster.

    Example:
        >>> isinstance(cpu_multiplies_bf16(), bool)
        True
    """
    # torch has no public query for these CPU features; these two private checks are the ones
    # its own CPU kernels dispatch on. Fail loudly if a torch release renames them.
    try:
        avx512_bf16 = torch.cpu._is_avx512_bf16_supported
        amx = torch.cpu._is_amx_tile_supported
    except AttributeError as err:
        raise RuntimeError(
            f"torch {torch.__version__} has no torch.cpu._is_avx512_bf16_supported or "
            "torch.cpu._is_amx_tile_supported, which cpu_multiplies_bf16 reads; "
            "torchrl_cvae/utils/precision.py needs updating for this torch."
        ) from err
    return bool(avx512_bf16() or amx())


def cpu_bf16_or_none() -> bool | None:
    """:func:`cpu_multiplies_bf16`, or ``None`` where this torch cannot tell: for records of the
    machine, which should not stop a float32 run over a renamed private query.

    Example:
        >>> cpu_bf16_or_none() in (True, False, None)
        True
    """
    try:
        return cpu_multiplies_bf16()
    except RuntimeError:
        return None


def warn_if_emulated(precision: str, device: torch.device | str) -> None:
    """A ``RuntimeWarning`` when ``precision="bf16"`` would run on a CPU that emulates it.

    Example:
        >>> warn_if_emulated("fp32", "cpu")  # float32: nothing to say
    """
    if precision == "bf16" and torch.device(device).type == "cpu" and not cpu_multiplies_bf16():
        warnings.warn(
            "precision=bf16 on a CPU without AVX-512 BF16 or AMX: torch emulates the bfloat16 "
            "matmuls there, and a SAC update ran about 7.5x slower than in float32 on such a "
            "CPU (docs/benchmarks.md). Use precision=fp32 on this machine.",
            RuntimeWarning,
            stacklevel=2,
        )


def _to_float32(module: nn.Module, inputs: tuple, output: torch.Tensor) -> torch.Tensor:
    # .float() returns the tensor itself when it is float32 already: free outside autocast
    return output.float() if output.is_floating_point() else output


def float32_outputs(module: nn.Module) -> nn.Module:
    """``module`` with a forward hook that hands its output on as float32 (a no-op outside
    autocast); its state dict is unchanged. Returns ``module``.

    Example:
        >>> net = float32_outputs(nn.Linear(3, 2))
        >>> with autocast("bf16", "cpu"):
        ...     net(torch.ones(1, 3)).dtype
        torch.float32
    """
    module.register_forward_hook(_to_float32)
    return module
