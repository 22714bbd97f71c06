"""Overrides as the dispatcher hands them to the verb's job: the documented
``metadata.FIELD=VALUE`` of ``study run`` composes (a free dict in RunConfig)."""
from __future__ import annotations

from harness_helpers import study_cli

from study.cli_overrides import compose_verb, rewrite_overrides
from study.config import to_object

RUN = ["study=s", "participant=P01"]


def test_documented_metadata_override_composes():
    cfg = to_object(compose_verb("run", [*RUN, "metadata.age_band=25-34",
                                         "metadata.handedness=left"]), "run")
    assert cfg.metadata == {"age_band": "25-34", "handedness": "left"}
    # the explicit forms still work
    assert to_object(compose_verb("run", [*RUN, "+metadata.age_band=25-34"])).metadata == {
        "age_band": "25-34"}
    assert to_object(compose_verb("run", [*RUN, "++metadata.age_band=18-24"])).metadata == {
        "age_band": "18-24"}


def test_only_free_dict_fields_are_rewritten():
    assert rewrite_overrides("run", ["seed=1", "protocol.name=x", "metadata.a=1",
                                     "+metadata.b=2", "apparatus.frames.enabled=true"]) == [
        "seed=1", "protocol.name=x", "++metadata.a=1", "+metadata.b=2",
        "apparatus.frames.enabled=true"]
    assert rewrite_overrides("plan", ["protocol.name=x"]) == ["protocol.name=x"]


def test_metadata_override_through_the_command_line():
    r = study_cli("run", "--cfg", "job", *RUN, "metadata.age_band=25-34")
    assert r.returncode == 0, r.stderr
    assert "metadata:\n  age_band: 25-34" in r.stdout
    r = study_cli("run", "--multirun", "--cfg", "job", *RUN)  # sanity: still one-line refusals
    assert r.returncode == 2
