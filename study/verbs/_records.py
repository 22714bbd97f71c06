"""Shared by the record verbs (tlx, status, export, correct, plan): opening the study's store and
refusing to prompt where nobody can answer."""
from __future__ import annotations

import sys

from contracts.errors import require
from study.errors import UserError


def require_study(study) -> str:
    require(bool(study), "study", study, "required: study=NAME names the study's records")
    return str(study)


def in_multirun() -> bool:
    """True inside a Hydra ``--multirun`` job (whose workers have no terminal)."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode
    except ImportError:  # pragma: no cover
        return False
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def require_prompt_possible(verb: str, allow_piped_input: bool = False) -> None:
    """Refuse to prompt inside a multirun job, or with no terminal on stdin unless the caller
    asked for piped input explicitly."""
    if in_multirun():
        raise UserError(f"study {verb} prompts for input and never does so inside a --multirun "
                        "job; run it on its own")
    if not allow_piped_input and not sys.stdin.isatty():
        raise UserError(f"study {verb} prompts for input but stdin is not a terminal; run it "
                        "in a terminal (or pass allow_piped_input=true to read answers from "
                        "stdin)")


def open_store(storage, study: str, *, create: bool = False):
    from study.storage import StudyStore

    return StudyStore.from_config(storage, study, create=create)
