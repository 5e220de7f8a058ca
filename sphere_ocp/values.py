"""Checks of single values read from files; errors name the key and what was expected.

A message quotes the value it refuses through :func:`~sphere_ocp.errors.shown`, so a
huge or deeply nested value costs no more than its first items.
"""

from __future__ import annotations

import math

import numpy as np

from sphere_ocp.errors import ConfigError, shown

_REAL_TYPES = (int, float, np.integer, np.floating)


def number(value: object, key: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    """A finite real number (not a bool, not a string), optionally > 0 or >= 0.

    Raises
    ------
    ConfigError
        Naming ``key`` and what was expected.
    """
    if isinstance(value, bool) or not isinstance(value, _REAL_TYPES):
        raise ConfigError(f"expected a number, got {shown(value)}", key=key)
    try:
        out = float(value)
    except OverflowError:  # an integer beyond a float's range (about 1.8e308)
        raise ConfigError(f"expected a finite number, got {shown(value)}", key=key) from None
    if not math.isfinite(out):
        raise ConfigError(f"expected a finite number, got {shown(value)}", key=key)
    if positive and not out > 0:
        raise ConfigError(f"expected a positive value, got {shown(value)}", key=key)
    if nonnegative and out < 0:
        raise ConfigError(f"expected a non-negative value, got {shown(value)}", key=key)
    return out


def optional_positive(value: object, key: str) -> float | None:
    """``None``, or a positive number."""
    return None if value is None else number(value, key, positive=True)


def boolean(value: object, key: str) -> bool:
    """``true`` or ``false``: a bool, nothing else (not ``yes``, ``on``, 1 or ``"true"``).

    Raises
    ------
    ConfigError
        Naming ``key``.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise ConfigError(f"expected true or false, got {shown(value)}", key=key)
