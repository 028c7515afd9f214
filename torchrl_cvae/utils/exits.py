"""The exit behind an error: a signal handler's stop that library code reported as something else.

A signal handler runs between any two bytecodes of the main thread, so the exception it raises to
stop the process can start inside library code. There a context manager's exit may fail on it and
raise an ordinary error in its place: tensordict's ``to_module`` block (TorchRL's SAC loss runs
one) returns a tensordict from ``__exit__``, whose truth value raises
``RuntimeError: Converting a tensordict to boolean value is not permitted``. submitit's SIGUSR2
handler requeues a preempted job by raising ``SystemExit`` that way; the pipeline's SIGTERM
handler raises ``Terminated``. Code that handles ordinary errors (a lane that fails alone, a
compiler fallback) asks :func:`exit_within` first.
"""

from __future__ import annotations

__all__ = ["exit_within"]


def exit_within(err: BaseException) -> BaseException:
    """``err``, or a fresh copy of the stop it replaced while that stop propagated.

    A stop is a ``BaseException`` that is not an ``Exception`` (``SystemExit``,
    ``KeyboardInterrupt``, the pipeline's ``Terminated``; not ``GeneratorExit``), found on
    ``err``'s chain of ``__context__``. ``err`` itself is returned when it is a stop already or
    replaced none.

    Example:
        >>> try:
        ...     try:
        ...         raise SystemExit(144)
        ...     except SystemExit:
        ...         raise RuntimeError("an exit that failed on it")
        ... except RuntimeError as err:
        ...     stop = exit_within(err)
        >>> type(stop).__name__, stop.code
        ('SystemExit', 144)
        >>> exit_within(ValueError("no stop behind it")).args
        ('no stop behind it',)
    """
    if not isinstance(err, Exception):
        return err
    seen: set[int] = set()
    inner = err.__context__
    while inner is not None and id(inner) not in seen:
        seen.add(id(inner))
        if not isinstance(inner, (Exception, GeneratorExit)):
            return type(inner)(*inner.args)
        inner = inner.__context__
    return err
