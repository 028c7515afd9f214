"""The roundings the pages use."""

from __future__ import annotations

import numpy as np


def _signed(text: str) -> str:
    """U+2212 for the minus; no sign on a number that rounds to zero (``0.00``, not ``−0.00``)."""
    if text.startswith("-") and not text.strip("-0."):
        text = text[1:]
    return text.replace("-", "−")


def f1(x: float) -> str:
    """One decimal, U+2212 for the minus."""
    return _signed(f"{x:.1f}")


def f2(x: float) -> str:
    """Two decimals."""
    return _signed(f"{x:.2f}")


def f3(x: float) -> str:
    """Three decimals."""
    return _signed(f"{x:.3f}")


def sig(x: float, digits: int) -> str:
    """``digits`` significant digits, written out (``0.00002``, ``30``), not in e-notation."""
    text = np.format_float_positional(
        float(x), precision=digits, unique=False, fractional=False, trim="k"
    )
    return _signed(text.rstrip("."))


def steps(x: float) -> str:
    """Env steps with a thousands comma."""
    return f"{int(x):,}"


def integer(x: float) -> str:
    """A whole number (a count)."""
    return f"{float(x):.0f}"
