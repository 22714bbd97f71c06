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
