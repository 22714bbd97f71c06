"""Run a participant's session: ``study run study=NAME participant=ID``.

Shows the plan, runs the trials in order with the configured operator (``operator=synthetic``
headless; ``keyboard``/``gamepad`` for a person), the assisted trials driven by the study's
segmenter model (``study fit``), and commits every trial the moment it ends. NASA-TLX forms are
taken where the protocol says. ``resume=true`` continues an interrupted session (the attempt in
progress is recorded as aborted and run again with the same seed); ``new_session=true`` starts
another session for a participant who has finished. For a person, ``consent=confirmed`` records
that the experimenter confirmed informed consent (otherwise it is asked), and the protocol's
metadata fields are asked unless given as ``metadata.FIELD=VALUE``. The answers come from the
terminal; ``allow_piped_input=true`` reads them from a pipe or file (one answer per line).

Many synthetic participants in parallel, into the same study:
``study run --multirun study=S participant=P01,P02,P03,P04 hydra/launcher=joblib``
(torch uses one thread per worker; ``hydra/launcher=slurm`` for a cluster:
``protocols/hydra/launcher/slurm.yaml``).
"""
from __future__ import annotations

from study.session.runner import RunConfig, run_participant


def register(cs) -> None:
    cs.store(name="base_run", node=RunConfig)


def run(cfg: RunConfig) -> dict:
    from study.verbs._records import require_prompt_possible

    return run_participant(cfg, ensure_prompt_possible=lambda: require_prompt_possible(
        "run", cfg.allow_piped_input))
