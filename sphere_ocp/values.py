"""Checks of single values read from files; errors name the key and what was expected."""

from __future__ import annotations

import math

import numpy as np

from sphere_ocp.errors import ConfigError


def number(value: object, key: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite real number (not a bool, not a string), optionally > 0 or >= 0.

    Raises
    ------
    ConfigError
        Naming ``key`` and what was expected.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(f"expected a number, got {value!r}", key=key)
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(f"expected a finite number, got {value!r}", key=key)
    if positive and not out > 0:
        raise ConfigError(f"expected a positive value, got {value!r}", key=key)
    if nonnegative and out < 0:
        raise ConfigError(f"expected a non-negative value, got {value!r}", key=key)
    return out


def optional_positive(value: object, key: str) -> float | None:
    """``None``, or a positive number."""
    return None if value is None else number(value, key, positive=True)
