"""Bad configuration gives one clear line naming the key (composition via study.config.compose,
and through the real command line)."""
from __future__ import annotations

import pytest
from harness_helpers import study_cli

from study.config import ConfigError, compose, to_object


def _compose_error(config: str, overrides: list[str]) -> str:
    with pytest.raises(Exception) as info:
        to_object(compose(config, overrides))
    return str(info.value)


def test_unknown_protocol_key_is_rejected():
    msg = _compose_error("plan", ["protocol.blocks.0.trails=3"])
    assert "trails" in msg
    msg = _compose_error("plan", ["protocol.conditons=[a]"])
    assert "conditons" in msg


@pytest.mark.parametrize("override, key", [
    ("protocol.blocks.0.condition=assited", "protocol.blocks[0].condition"),
    ("protocol.blocks.1.phase=warmup", "protocol.blocks[1].phase"),
    ("protocol.blocks.2.trials=0", "protocol.blocks[2].trials"),
    ("protocol.counterbalance=random", "protocol.counterbalance"),
    ("protocol.n_left_pegs=0", "protocol.n_left_pegs"),
    ("protocol.participant_fields.0.name=name", "protocol.participant_fields[0].name"),
    ("protocol.participant_id_pattern='(P'", "protocol.participant_id_pattern"),
    ("protocol.blocks.3.trials=5", "protocol.blocks"),
])
def test_bad_protocol_values_name_the_key(override, key):
    with pytest.raises(ConfigError) as info:
        to_object(compose("plan", [override]))
    msg = str(info.value)
    assert msg.startswith(key) and "\n" not in msg


def test_wrong_type_is_rejected():
    msg = _compose_error("plan", ["protocol.blocks.0.trials=three"])
    assert "trials" in msg


@pytest.mark.parametrize("config, overrides, key", [
    ("status", [], "study="),
    ("tlx", ["study=s", "participant=P01"], "block="),
    ("tlx", ["study=s", "participant=P01", "block=3", "entry=3"], "entry="),
    ("export", ["study=s", "formats=[xlsx]"], "formats="),
    ("correct", ["study=s", "target=everything"], "target="),
    ("correct", ["study=s", "target=tlx", "participant=P01", "block=3", "field=mental",
                 "value=50", "by=AB"], "reason="),
    ("status", ["study=s", "storage.busy_timeout_s=-1"], "storage.busy_timeout_s="),
    ("status", ["study=../x"], "study="),
])
def test_verb_configs_name_the_key(config, overrides, key):
    with pytest.raises(ConfigError) as info:
        obj = to_object(compose(config, overrides))
        if config == "status":  # the study name is checked when the store opens
            from study.storage import check_study_name

            check_study_name(obj.study)
    assert str(info.value).startswith(key)


def test_cli_gives_one_line_errors(tmp_path):
    for args, needle in [
        (["plan", "protocol.blocks.0.trails=3"], "protocol.blocks.0.trails"),
        (["plan", "protocol.blocks.0.condition=assited"], "protocol.blocks[0].condition"),
        (["status", f"storage.root={tmp_path}", "study=nostudy"], "no study 'nostudy'"),
        (["tlx", f"storage.root={tmp_path}", "study=s", "participant=P01"], "block="),
        (["fit", "study=s", "demos=d", "segmenter.visual.image_size=8"],
         "segmenter.visual.image_size=8 is invalid: must be >= 16"),
        (["fit", "study=s", "demos=d", "segmenter.visual.swa_fraction=1.5"],
         "segmenter.visual.swa_fraction=1.5 is invalid"),
    ]:
        r = study_cli(*args)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], (args, r.stderr)
        assert "Traceback" not in r.stderr


@pytest.mark.parametrize("verb, overrides, key", [
    ("fit", ["study=s", "++segmenter.visual.epoch=3"], "segmenter.visual.epoch"),
    ("fit", ["study=s", "+segmenter.typo=1"], "segmenter.typo"),
    ("main", ["++n_demo=3"], "n_demo"),
    ("run", ["study=s", "participant=P01", "+apparatus.frames.fps=5"], "apparatus.frames.fps"),
])
def test_keys_added_with_plus_are_refused_unless_a_schema_declares_them(verb, overrides, key):
    """Hydra's ``+``/``++`` lift the struct flag and ``to_object`` would drop the new key without
    a word: a misspelt ``++segmenter.visual.epoch=3`` must fail, naming the key."""
    with pytest.raises(ConfigError) as info:
        to_object(compose(verb, overrides), verb)
    msg = str(info.value)
    assert f"unknown config key {key!r}" in msg and f"study {verb} --help" in msg
    assert "\n" not in msg
    ok = [o.replace("+", "").replace("epoch=", "epochs=") for o in overrides[-1:]]
    if verb == "fit" and "epochs" in ok[0]:  # the declared spelling composes
        assert to_object(compose(verb, overrides[:-1] + ok)).segmenter.visual.epochs == 3


#: (verb, its other overrides, a numeric key): every float/int field is a finite number within
#: the range its schema's comment documents, checked at composition.
NUMERIC_KEYS = [
    ("plan", [], "protocol.rest_between_blocks_s"),
    ("plan", [], "protocol.blocks.0.rest_after_s"),
    ("trial", [], "apparatus.timestep"),
    ("trial", [], "apparatus.frames.hz"),
    ("trial", [], "apparatus.task.timeout_s"),
    ("trial", [], "apparatus.grasp.capture_radius_m"),
    ("trial", [], "apparatus.robot.servo_kp"),
    ("trial", [], "apparatus.board.tube_mass_kg"),
    ("trial", [], "assistance.blend_s"),
    ("trial", [], "assistance.yield_time_s"),
    ("trial", [], "operator.reaction_time_s"),
    ("trial", [], "operator.motor_noise"),
    ("trial", ["operator=keyboard"], "operator.linear_speed"),
    ("trial", ["operator=network"], "operator.network.hold_s"),
    ("trial", ["operator=gamepad"], "operator.gamepad.scale"),
    ("status", ["study=s"], "storage.busy_timeout_s"),
    ("demos", [], "skill_spread"),
]


def _shown(key: str) -> str:
    """The key as the message names it (list items as [i])."""
    import re

    return re.sub(r"\.(\d+)\.", r"[\1].", key)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e308", "-1"])
@pytest.mark.parametrize("verb, overrides, key", NUMERIC_KEYS)
def test_every_config_number_is_finite_and_in_range(verb, overrides, key, value):
    with pytest.raises(ConfigError) as info:
        to_object(compose(verb, [*overrides, f"{key}={value}"]), verb)
    msg = str(info.value)
    assert msg.startswith(f"{_shown(key)}=") and "is invalid" in msg and "\n" not in msg, msg


@pytest.mark.parametrize("override, key", [
    ("apparatus.board.view_centre=[0,0,inf]", "apparatus.board.view_centre="),
    ("apparatus.board.left_pegs=[[nan,0.0]]", "apparatus.board.left_pegs="),
    ("apparatus.robot.trocar=[0,1e308,0]", "apparatus.robot.trocar="),
    ("seed=-1", "seed="), ("trial_index=1000001", "trial_index="),
])
def test_coordinates_and_seeds_are_finite_and_in_range(override, key):
    with pytest.raises(ConfigError) as info:
        to_object(compose("trial", [override]), "trial")
    assert str(info.value).startswith(key) and "\n" not in str(info.value)
