"""The error a configuration value raises, and the one-line check that raises it."""
from __future__ import annotations

from typing import Any


class ConfigError(ValueError):
    """A configuration value a user can get wrong; the message is one line naming the key."""


def require(cond: bool, key: str, value: Any, allowed: str) -> None:
    """Raise :class:`ConfigError` ``"key=value is invalid: allowed"`` unless ``cond`` holds.

    Parameters
    ----------
    cond : bool
        The check.
    key : str
        The parameter's full name as a user writes it (``apparatus.frames.hz``).
    value : Any
        The value given.
    allowed : str
        What is allowed, e.g. ``"must be > 0"``.
    """
    if not cond:
        raise ConfigError(f"{key}={value!r} is invalid: {allowed}")


def require_finite_range(key: str, value: Any, lo: float, hi: float, *, lo_open: bool = False,
                         hi_open: bool = False, unit: str = "") -> None:
    """Raise :class:`ConfigError` unless ``value`` is a finite number within ``lo`` .. ``hi``.

    ``nan``, ``inf`` and numbers past the range (``1e308`` rest seconds) are refused in one
    line naming the key and the range, ``key=inf is invalid: must be a finite number in
    [0, 3600] s``.

    Parameters
    ----------
    key : str
        The parameter's full name as a user writes it.
    value : Any
        The value given.
    lo, hi : float
        The range's ends.
    lo_open, hi_open : bool
        Exclude that end (``(0, 1]``).
    unit : str
        Appended to the range in the message (``s``, ``m``).
    """
    import math

    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value)
          and (value > lo if lo_open else value >= lo)
          and (value < hi if hi_open else value <= hi))
    if not ok:
        span = (f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
                + (f" {unit}" if unit else ""))
        raise ConfigError(f"{key}={value!r} is invalid: must be a finite number in {span}")
