"""A function that runs through :func:`torch.compile` when it can, and eagerly when it cannot.

The policy updaters (:class:`~torchrl_cvae.trainers.GuardedUpdater`) and the world-model trainers
(:class:`~torchrl_cvae.trainers.TotalLoss`) compile their losses the same way, through
:class:`CompiledCall`: inductor with this project's settings, compilation on the first call, and
one warning and an eager fallback when the compiler fails (no C++ compiler on the machine, say).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import torch

from torchrl_cvae.utils import exit_within

__all__ = ["CompiledCall"]

R = TypeVar("R")


class CompiledCall(Generic[R]):
    """``fn``, compiled by :func:`torch.compile` on the first call, with an eager fallback.

    Args:
        fn: the function to run.

    Keyword Args:
        compile: ``False`` (``fn`` runs as it is); ``True`` to compile with inductor and the
            settings of :func:`~torchrl_cvae.trainers.compile_options.inductor_compile_kwargs`;
            or a dict of :func:`torch.compile` kwargs, e.g. ``{"backend": "aot_eager"}``.
        what: the compiled thing, as the fallback warning names it (``"the SAC loss"``).
        fallback: what the warning says happens instead (``"the SAC updates run eagerly"``).

    The first call compiles. If it raises, ``fn`` is called eagerly with the same arguments: a
    compiler failure then gives one ``RuntimeWarning`` that names the root cause, and every later
    call is eager (:attr:`compiled` turns ``False``); a bad argument raises ``fn``'s own error,
    without the warning.

    Examples:
        >>> square = CompiledCall(lambda x: x * x, compile={"backend": "eager"}, what="a square",
        ...                       fallback="it runs eagerly")
        >>> square(torch.tensor(3.0)), square.compiled
        (tensor(9.), True)
    """

    def __init__(
        self,
        fn: Callable[..., R],
        *,
        compile: bool | dict[str, Any] = False,
        what: str,
        fallback: str,
    ) -> None:
        self.eager = fn
        self._what, self._fallback = what, fallback
        self._fn: Callable[..., R] = fn
        self._checked = True
        if compile:
            # imported here: inductor internals are only needed when compiling
            from torchrl_cvae.trainers.compile_options import inductor_compile_kwargs

            options = inductor_compile_kwargs(compile if isinstance(compile, dict) else {})
            self._fn = torch.compile(fn, **options)
            self._checked = False  # compilation happens on the first call

    @property
    def compiled(self) -> bool:
        """Whether calls run compiled (``False`` after falling back to eager)."""
        return self._fn is not self.eager

    def __call__(self, *args: Any) -> R:
        if self._checked:
            return self._fn(*args)
        try:
            result = self._fn(*args)
        except Exception as err:  # noqa: BLE001 - a compiler failure, or a bad argument:
            if (stop := exit_within(err)) is not err:  # a signal's stop during the compilation
                raise stop from err
            result = self.eager(*args)  # a bad argument raises here, with eager's error
            root: BaseException = err
            # BackendCompilerFailed keeps the compiler's own error as inner_exception
            while (inner := getattr(root, "inner_exception", None) or root.__cause__) is not None:
                root = inner
            reason = (str(root).strip().splitlines() or [""])[0]
            warnings.warn(
                f"torch.compile of {self._what} failed ({type(root).__name__}: {reason}); "
                f"{self._fallback}.",
                RuntimeWarning,
                stacklevel=3,
            )
            self._fn = self.eager
        self._checked = True
        return result
