"""Validation of the interaction parameters: one scalar at a time, with physical
bounds, raising :class:`trackcore.parameters.ParameterError` that names the
parameter, its value and its unit."""
from __future__ import annotations

import math

from ..parameters import ParameterError

__all__ = ["check_range", "check_choice"]


def check_range(name: str, value, unit: str, low: float, high: float, *, low_open: bool = True,
                high_open: bool = False) -> float:
    """``value`` as a float if it is a finite real number within (low, high] (ends
    open or closed as told); otherwise a ParameterError naming ``name``."""
    u = f" {unit}" if unit else ""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a real number{u}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a real number{u}, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be finite{u}, got {v!r}")
    below = v <= low if low_open else v < low
    above = v >= high if high_open else v > high
    if below or above:
        lo = "(" if low_open else "["
        hi = ")" if high_open else "]"
        raise ParameterError(f"{name} must lie in {lo}{low:g}, {high:g}{hi}{u}, got {v!r}")
    return v


def check_choice(name: str, value, choices) -> str:
    """``value`` if it is one of ``choices`` (strings), else a ParameterError."""
    if value not in choices:
        raise ParameterError(f"{name} must be one of {', '.join(repr(c) for c in choices)}, got {value!r}")
    return value
