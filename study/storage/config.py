"""The storage schema (``protocols/storage/*.yaml``) and study-name rules."""
from __future__ import annotations

import re
from dataclasses import dataclass

from contracts.errors import require, require_finite_range

STUDY_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


@dataclass
class StorageConfig:
    #: Folder holding one folder per study (``<root>/<study>/study.sqlite``); relative to the
    #: current directory unless absolute.
    root: str = "studies"
    #: How long a writer waits for another process's write transaction, s, (0, 3600].
    busy_timeout_s: float = 60.0

    def __post_init__(self) -> None:
        require(bool(self.root), "storage.root", self.root, "must be a folder path")
        require_finite_range("storage.busy_timeout_s", self.busy_timeout_s, 0, 3600,
                             lo_open=True, unit="s")


def check_study_name(name) -> str:
    from contracts.errors import ConfigError

    if not isinstance(name, str) or not STUDY_NAME.match(name):
        raise ConfigError(f"study={name!r} is invalid: a study name is 1-64 letters, digits, "
                          "'_', '.', '-' (starting with a letter or digit)")
    return name


def register(cs) -> None:
    cs.store(group="storage", name="base_storage", node=StorageConfig)
