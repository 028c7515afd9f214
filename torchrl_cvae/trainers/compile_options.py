"""Inductor settings that make a compiled SAC or DDPG loss fast on CPU.

Everything from ``torch._inductor``/``torch._functorch`` is imported on first use, when an updater
is built with ``compile=True``: an eager run never depends on those private modules.

Why a partitioner: by default AOTAutograd splits the joint forward/backward graph with a min-cut
"rematerialisation" partitioner. For ReLU MLPs it saves a ``bool`` mask (``relu_out <= 0``) per
hidden layer for the backward instead of the float activation, to save memory. On CPU, inductor
writes those masks with a vectorised bool store that is very slow with torch 2.13 on this AVX-512
machine: storing one 2 x 256 x 256 mask took 0.71 ms where eager ``x <= 0`` takes 0.03 ms
(``python investigations/inductor_mask_store.py``). Two such kernels made the compiled SAC loss
forward as slow as the eager one. Saving the forward activations as they are
(:func:`torch._functorch.partitioners.default_partition`) removes the mask kernels; the backward
recomputes the comparison inside a float kernel. The memory cost is a few float activations of
batch x width, negligible at RL sizes.
"""

from __future__ import annotations

import functools
from typing import Any

# SaveActivationsPartitioner is built on first access, by __getattr__ below
__all__ = ["SaveActivationsPartitioner", "inductor_compile_kwargs"]  # noqa: F822


@functools.cache
def _partitioner_class() -> type:
    """Build :class:`SaveActivationsPartitioner` on first use.

    Its base class lives in ``torch._inductor``: importing that here, at the top of the module,
    would make every trainer import (and so every eager run) depend on inductor internals. The
    class is built once (``functools.cache``), so ``isinstance`` checks and patches see one class.
    """
    from collections.abc import Sequence

    import torch
    from torch._inductor.custom_graph_pass import CustomPartitionerFn, get_hash_for_files

    class SaveActivationsPartitioner(CustomPartitionerFn):
        """AOTAutograd partitioner that saves forward activations for the backward (no masks)."""

        def __call__(
            self, gm: torch.fx.GraphModule, joint_inputs: Sequence[object], **kwargs: Any
        ) -> tuple[torch.fx.GraphModule, torch.fx.GraphModule]:
            from torch._functorch.partitioners import default_partition

            kwargs.pop("compiler", None)  # a min-cut option that default_partition does not take
            return default_partition(gm, joint_inputs, **kwargs)

        def uuid(self) -> bytes:
            # Part of inductor's FX-graph cache key: a change to this file invalidates the cache.
            return get_hash_for_files((__file__,))

    # pickle (inductor may ship its config to compile workers) finds it through __getattr__ below
    SaveActivationsPartitioner.__module__ = __name__
    SaveActivationsPartitioner.__qualname__ = "SaveActivationsPartitioner"
    return SaveActivationsPartitioner


def __getattr__(name: str) -> Any:
    # PEP 562: ``from compile_options import SaveActivationsPartitioner`` builds the class lazily
    if name == "SaveActivationsPartitioner":
        return _partitioner_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def inductor_compile_kwargs(options: dict[str, Any]) -> dict[str, Any]:
    """``torch.compile`` kwargs with this module's inductor settings added.

    Two inductor options are set unless the caller set them: ``custom_partitioner_fn``, a
    :class:`SaveActivationsPartitioner` (pass ``None`` to keep inductor's min-cut partitioner),
    and ``fallback_random=True``, so random draws happen in program order through ATen (inductor
    otherwise reorders them, and a compiled update would draw its two action samples in swapped
    order compared with an eager one). Nothing is added for another backend, or when a ``mode``
    is given (``torch.compile`` accepts either ``mode`` or ``options``).

    Examples:
        >>> kwargs = inductor_compile_kwargs({})
        >>> type(kwargs["options"]["custom_partitioner_fn"]).__name__
        'SaveActivationsPartitioner'
        >>> inductor_compile_kwargs({"backend": "aot_eager"})
        {'backend': 'aot_eager'}
    """
    kwargs = dict(options)
    if kwargs.get("backend", "inductor") != "inductor" or kwargs.get("mode") is not None:
        return kwargs
    inductor_options = dict(kwargs.get("options") or {})
    inductor_options.setdefault("custom_partitioner_fn", _partitioner_class()())
    inductor_options.setdefault("fallback_random", True)
    kwargs["options"] = inductor_options
    return kwargs
