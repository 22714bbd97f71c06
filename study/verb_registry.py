"""The verbs, listed once: each verb's module (with ``run(cfg)`` and ``register(cs)``, which
stores its config schema), its one-line summary, and its primary config
``protocols/<verb>.yaml``. The console script (:mod:`study.cli`), the schema registration
(:func:`study.config.schema.register_schemas`) and the tests read the verbs from here. Imports
nothing heavy: ``study --help`` lists the verbs from this module alone."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Verb:
    module: str
    summary: str


#: Verb name -> its module and summary; its primary config is ``protocols/<verb>.yaml``.
VERBS: dict[str, Verb] = {
    "demos": Verb("study.verbs.demos", "record a demonstration dataset with synthetic operators"),
    "trial": Verb("study.verbs.trial", "run one trial of the apparatus and write its trial file"),
    "fit": Verb("study.verbs.fit", "train the study's segmenter on recorded demonstrations"),
    "evaluate": Verb("study.verbs.evaluate",
                     "the segmenter's accuracy (Table I) and latency (Table II) vs baselines"),
    "run": Verb("study.verbs.run", "run a participant's session (resume=true continues one)"),
    "report": Verb("study.verbs.report", "write the study's report (tables, statistics, figures)"),
    "power": Verb("study.verbs.power",
                  "sample size from a pilot: simulated power of the report's primary tests"),
    "calibrate": Verb("study.verbs.calibrate",
                      "type-I error and power of the primary analysis on a simulated population"),
    "main": Verb("study.verbs.main", "the whole pipeline on the embedded defaults"),
    "plan": Verb("study.verbs.plan", "show a participant's counterbalanced session plan"),
    "tlx": Verb("study.verbs.tlx", "take a NASA-TLX form (at the prompt, or from a paper form)"),
    "status": Verb("study.verbs.status", "where a study stands: sessions, trials, TLX forms"),
    "export": Verb("study.verbs.export", "write the tidy tables as CSV and Parquet"),
    "import": Verb("study.verbs.import_records",
                   "bring in tidy tables of a study run elsewhere (validated, all or nothing)"),
    "correct": Verb("study.verbs.correct", "correct a recorded value, kept in the audit log"),
    "verify": Verb("study.verbs.verify",
                   "check a study's database, audit log and trial files; repair=true recovers"),
}


#: Modules of the config groups' schemas (each with ``register(cs)``), beside the verbs'.
COMPONENT_SCHEMA_MODULES: tuple[str, ...] = (
    "study.protocol.schema", "study.storage.config", "segmenter.config",
)


def schema_modules() -> tuple[str, ...]:
    """Every module whose ``register(cs)`` stores schemas: the components', then each verb's."""
    return COMPONENT_SCHEMA_MODULES + tuple(v.module for v in VERBS.values())
