"""Where a study stands: its participants, their sessions and state, trials done and remaining,
attempts aborted or left in progress by a crash, NASA-TLX forms missing, and paper forms whose
double entry is not yet resolved.

    study status study=NAME
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from omegaconf import MISSING

from study.storage.config import StorageConfig
from study.verbs._records import open_store, require_study


@dataclass
class StatusConfig:
    study: Optional[str] = None
    storage: StorageConfig = MISSING

    def __post_init__(self) -> None:
        require_study(self.study)


def register(cs) -> None:
    cs.store(name="base_status", node=StatusConfig)


def run(cfg: StatusConfig):
    with open_store(cfg.storage, cfg.study) as store:
        st = store.status()
    print("\n".join(st.lines()))
    return st
