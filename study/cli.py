"""The ``study`` console script: ``study VERB key=value ...``.

The first word is a verb; the rest are Hydra overrides (``--multirun`` included). Hydra's
``--multirun`` needs ``@hydra.main``, so the dispatcher strips the verb from ``sys.argv`` and hands
the rest to that verb's Hydra entry, whose primary config is ``protocols/<verb>.yaml`` found through
the installed ``protocols`` package (``pkg://protocols``).

``study --help`` lists the verbs; ``study VERB --help`` shows the verb's purpose and its composed
config.
"""
from __future__ import annotations

import importlib
import os
import sys
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])


@dataclass(frozen=True)
class Verb:
    module: str
    summary: str


#: Verb name -> module (with ``run(cfg)``); each verb's config is ``protocols/<verb>.yaml``.
VERBS: dict[str, Verb] = {
    "demos": Verb("study.verbs.demos", "record a demonstration dataset with synthetic operators"),
    "trial": Verb("study.verbs.trial", "run one trial of the apparatus and write its trial file"),
    "fit": Verb("study.verbs.fit", "train the study's segmenter on recorded demonstrations"),
    "evaluate": Verb("study.verbs.evaluate",
                     "the segmenter's accuracy (Table I) and latency (Table II) vs baselines"),
    "run": Verb("study.verbs.run", "run a participant's session (resume=true continues one)"),
    "report": Verb("study.verbs.report", "write the study's report (tables, statistics, figures)"),
    "main": Verb("study.verbs.main", "the whole pipeline on the embedded defaults"),
    "plan": Verb("study.verbs.plan", "show a participant's counterbalanced session plan"),
    "tlx": Verb("study.verbs.tlx", "take a NASA-TLX form (at the prompt, or from a paper form)"),
    "status": Verb("study.verbs.status", "where a study stands: sessions, trials, TLX forms"),
    "export": Verb("study.verbs.export", "write the tidy tables as CSV and Parquet"),
    "import": Verb("study.verbs.import_records",
                   "bring in tidy tables of a study run elsewhere (validated, all or nothing)"),
    "correct": Verb("study.verbs.correct", "correct a recorded value, kept in the audit log"),
}


def _usage() -> str:
    width = max(len(v) for v in VERBS)
    lines = ["usage: study VERB [key=value ...] [--multirun]", "", "verbs:"]
    lines += [f"  {name:<{width}}  {verb.summary}" for name, verb in VERBS.items()]
    lines += ["", "study VERB --help shows that verb's config; overrides are Hydra's syntax."]
    return "\n".join(lines)


def _fail(verb: str, message: str) -> "NoReturn":  # noqa: F821
    print(f"study {verb}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _composition_message(verb: str, exc: Exception) -> str:
    """One line for a Hydra composition error: the key or value, and what is allowed."""
    import re

    text = str(exc)
    m = re.search(r"Could not override '([^']+)'", text)
    if m:
        return (f"unknown config key {m.group(1)!r}; 'study {verb} --help' lists the allowed "
                f"keys")
    cause = str(exc.__cause__).splitlines()[0] if exc.__cause__ else ""
    first = text.splitlines()[0]
    m = re.search(r"Could not find '([^']+)'", text)
    if m:
        opts = [o for o in re.findall(r"^\t(\S+)$", text, flags=re.M)
                if not o.startswith("base_")]
        return f"no config {m.group(1)!r}" + (f"; available: {', '.join(opts)}" if opts else "")
    return f"{first}{': ' + cause if cause and cause not in first else ''}"


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return
    name, rest = argv[0], argv[1:]
    if name not in VERBS:
        _fail(name, f"unknown verb {name!r}; verbs: {', '.join(VERBS)}")
    module = importlib.import_module(VERBS[name].module)

    from study.config import ConfigError, compose, to_object
    from study.errors import USER_ERRORS

    multirun = any(a in ("-m", "--multirun") for a in rest)
    if any(a in ("-h", "--help") for a in rest):
        overrides = [a for a in rest if not a.startswith("-")]
        print(f"study {name}: {VERBS[name].summary}\n")
        print((module.__doc__ or "").strip() + "\n")
        from omegaconf import OmegaConf

        try:
            print(OmegaConf.to_yaml(compose(name, overrides)))
        except Exception as exc:  # composition errors are user errors here
            _fail(name, str(exc).splitlines()[0])
        return
    if not multirun:
        # Compose once ourselves so a bad key or value is one clear line, before anything runs.
        try:
            to_object(compose(name, [a for a in rest if not a.startswith("-")]), name)
        except ConfigError as exc:
            _fail(name, str(exc))
        except Exception as exc:
            if type(exc).__name__ in ("ConfigCompositionException", "MissingConfigException",
                                      "OverrideParseException"):
                _fail(name, _composition_message(name, exc))
            raise

    import hydra

    from study.config import register_schemas

    register_schemas()

    def task(cfg):
        try:
            obj = to_object(cfg, name)
            return module.run(obj)
        except USER_ERRORS as exc:
            _fail(name, str(exc))

    sys.argv = [f"study {name}", *rest]
    hydra.main(config_path="pkg://protocols", config_name=name, version_base="1.3")(task)()


if __name__ == "__main__":
    main()
