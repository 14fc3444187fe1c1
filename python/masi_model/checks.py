"""Argument checks shared by the torch layer (the config, training, evaluation, datasets)."""

from __future__ import annotations

import math
import numbers
from typing import Any


def is_number(value: Any) -> bool:
    """A real number that is not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_finite_number(value: Any) -> bool:
    """A real number, not a bool, that is finite (the test of every score before it is shown)."""
    return is_number(value) and math.isfinite(value)


def is_positive_number(value: Any, *, finite: bool = True) -> bool:
    """A real number > 0, not a bool; finite too unless ``finite=False``."""
    return is_number(value) and value > 0 and (not finite or math.isfinite(value))


def non_negative(value: Any, name: str) -> float:
    """``value`` as a float after checking it is a finite real number >= 0 (a threshold)."""
    if not is_number(value):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def choice(value: Any, name: str, options: tuple[str, ...]) -> str:
    """``value`` after checking it is one of the string ``options``."""
    listed = ", ".join(map(repr, options))
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a string, one of {listed}; got {type(value).__name__}")
    if value not in options:
        raise ValueError(f"{name} must be one of {listed}; got {value!r}")
    return value
