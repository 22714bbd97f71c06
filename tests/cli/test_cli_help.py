"""``study VERB --help``: purpose, config groups with their options, each key with type, default
and the schema's description."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from harness_helpers import REPO, one_line_error
from harness_helpers import study_cli

from study.cli_help import field_docs, group_options


@dataclass
class _Example:
    #: Above the field,
    #: on two lines.
    above: int = 1
    trailing: str = "x"  #: At the end of its line.
    below: float = 0.5
    """A docstring below the field."""
    meta: Optional[int] = field(default=None, metadata={"help": "From the field's metadata."})
    plain: bool = False


@dataclass
class _Derived(_Example):
    #: A field of the subclass.
    extra: int = 0


def test_field_docs_read_the_schema_conventions():
    docs = field_docs(_Derived)
    assert docs == {"above": "Above the field, on two lines.",
                    "trailing": "At the end of its line.",
                    "below": "A docstring below the field.",
                    "meta": "From the field's metadata.",
                    "extra": "A field of the subclass."}


def test_group_options_are_the_yaml_files_of_the_group_folder():
    for group in ("protocol", "operator", "assistance", "storage", "segmenter"):
        expected = sorted(p.stem for p in (REPO / "protocols" / group).glob("*.yaml"))
        assert group_options(group) == expected
    assert group_options("operator") == ["gamepad", "keyboard", "network", "synthetic"]


def _help(verb: str, *overrides: str) -> list[str]:
    r = study_cli(verb, "--help", *overrides)
    assert r.returncode == 0, r.stderr
    return r.stdout.splitlines()


def test_run_help_lists_groups_options_and_keys():
    lines = _help("run")
    text = "\n".join(lines)
    assert lines[0].startswith("study run: run a participant's session")
    assert "metadata fields are asked unless given" in text  # the verb module's docstring
    groups = {ln.split(":")[0].strip(): ln.split(":", 1)[1].strip() for ln in
              lines[lines.index("Config groups (GROUP=OPTION; the default first):") + 1:]
              [:5]}
    assert groups["protocol"] == "seed (default) | calibrate | seed_placebo | validity"
    assert groups["operator"] == "synthetic (default) | gamepad | keyboard | network"
    assert groups["assistance"].startswith("assist (default) | ")
    i = lines.index("  seed: int = 0")
    assert "The study's seed" in lines[i + 1]
    assert "  metadata: dict = {}" in lines
    assert "  participant: str (required)" in lines
    assert "  participant_index: int or null = null" in lines
    assert "  protocol: group = seed" in lines
    assert len(lines) < 90 and "rest_after_s" not in text  # no YAML dump


def test_help_follows_overrides_and_describes_status():
    lines = _help("run", "protocol=validity", "seed=7")
    assert "  protocol: group = validity" in lines and "  seed: int = 7" in lines
    lines = _help("status")
    assert "  storage: sqlite (default)" in lines and "  study: str or null = null" in lines
    assert any("'study status --cfg job'" in ln for ln in lines)


def test_help_with_a_bad_override_is_one_line():
    line = one_line_error(study_cli("status", "--help", "nokey=1"))
    assert "'nokey'" in line and "study, storage" in line


def test_the_verb_registry_is_the_one_list_of_verbs():
    """Each verb of the registry has its primary config ``protocols/<verb>.yaml`` and its schema
    module's ``register``; no primary config lacks a verb."""
    import importlib
    from importlib import resources

    from study.verb_registry import VERBS, schema_modules

    yamls = {p.name[:-5] for p in resources.files("protocols").iterdir()
             if p.name.endswith(".yaml") and not p.name.startswith("_")}
    assert yamls == set(VERBS)
    for name, verb in VERBS.items():
        module = importlib.import_module(verb.module)
        assert callable(module.run) and callable(module.register), name
        assert verb.module in schema_modules()


def test_every_verb_has_help():
    from study.verb_registry import VERBS

    for verb in VERBS:
        lines = _help(verb)
        assert lines[0].startswith(f"study {verb}: ")
        assert any(ln.startswith("Keys (") for ln in lines), verb


def test_every_key_of_every_verb_is_described():
    """Each top-level key of each verb's config has a description in its schema (a ``#:``
    comment above the field) or, for a config group, in its option's YAML header."""
    from study.verb_registry import VERBS
    from study.cli_help import key_rows
    from study.cli_overrides import compose_verb

    for verb in VERBS:
        cfg = compose_verb(verb, [], hydra_config=True)
        choices = {str(k): str(v) for k, v in cfg.hydra.runtime.choices.items()
                   if not str(k).startswith("hydra/") and v is not None}
        undescribed = [r["key"] for r in key_rows(cfg, choices) if not r["doc"]]
        assert undescribed == [], (f"study {verb} --help: no description of "
                                   f"{', '.join(undescribed)}; add a '#: ...' comment above "
                                   f"the field in the verb's config dataclass")
