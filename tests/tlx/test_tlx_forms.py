"""NASA-TLX forms as labs record them: the protocol declares its form (rating resolution, weighted
or raw, the six ratings or only the block's score), and the forms, the prompt, paper sheets, the
synthetic response model, the store and `study tlx` follow it; an entry off the form is one line
and nothing already recorded is lost."""
from __future__ import annotations

import io
import json
import sqlite3
from dataclasses import asdict

import numpy as np
import pytest
from harness_helpers import run_session, study_cli

from contracts.errors import ConfigError
from contracts.tlx_form import DEFAULT_FORM, FORM_IDS, TlxFormSpec
from study.config import compose, to_object
from study.protocol import make_plan, plan_rng
from study.session.model_forms import model_form
from study.storage import StorageError, StudyStore
from study.tlx import (KEYS, PAIRS, BlockObservations, Pick, TlxError, TlxForm, TlxResponseModel,
                       block_rng, compare_forms, paper_form_yaml, participant_rng,
                       read_paper_form, run_form)
from study.tlx.paper import template

RATINGS = {"mental": 70, "physical": 20, "temporal": 50, "performance": 30, "effort": 60,
           "frustration": 40}
PICKS = tuple(Pick(i, a, b, a) for i, (a, b) in enumerate(PAIRS, start=1))
RAW1 = TlxFormSpec(resolution="step1", weighting="raw")
CONT = TlxFormSpec(resolution="continuous")
WWL_ONLY = TlxFormSpec(record="score")


def load_protocol(name: str, overrides=()):
    """The protocol ``name`` as `study plan` composes it, with ``protocol.*`` overrides."""
    return to_object(compose("plan", [f"protocol={name}", *overrides])).protocol


def start(store, code: str, form: TlxFormSpec | None, *, synthetic: bool = True):
    """Enrol ``code`` and start a seed-protocol session whose stored protocol declares ``form``
    (None: a config without a protocol, as a session stored before forms were declared)."""
    proto = load_protocol("seed")
    p = store.enroll_participant(code, synthetic=synthetic, fields=proto.participant_fields,
                                 metadata={} if synthetic else {
                                     "age_band": "18-24", "handedness": "right",
                                     "surgical_experience": "none",
                                     "teleoperation_experience": "none"},
                                 consent=None if synthetic else "command_line")
    plan = make_plan(proto, p.index, plan_rng(0, p.index), participant=code, study_seed=0)
    config = {"test": True} if form is None else {"protocol": {"tlx": form.to_dict()}}
    return store.start_session(code, plan, config=config)


# -- the declaration -------------------------------------------------------------------------------
def test_the_protocol_declares_its_form_and_defaults_to_the_manual():
    assert load_protocol("seed").tlx.spec() == DEFAULT_FORM
    assert DEFAULT_FORM.id == "weighted-step5-scales" and len(FORM_IDS) == 12
    p = load_protocol("seed", ["protocol.tlx.resolution=continuous",
                               "protocol.tlx.weighting=raw", "protocol.tlx.record=score"])
    assert p.tlx.spec().id == "raw-continuous-score"
    assert asdict(p)["tlx"] == {"resolution": "continuous", "weighting": "raw",
                                "record": "score", "where": "participant_screen"}
    with pytest.raises(ConfigError, match=r"^protocol.tlx.resolution='step3' is invalid: "
                                          r"allowed: step5, step1, continuous$"):
        load_protocol("seed", ["protocol.tlx.resolution=step3"])
    for form_id in FORM_IDS:
        assert TlxFormSpec.from_id(form_id).id == form_id
    with pytest.raises(ValueError, match="'weighted-step2-scales' is not a NASA-TLX form"):
        TlxFormSpec.from_id("weighted-step2-scales")
    assert TlxFormSpec.from_mapping(None) == DEFAULT_FORM


def test_a_bad_declaration_is_one_line_at_the_command_line():
    r = study_cli("plan", "protocol.tlx.weighting=weightd", "participant_index=0")
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "study plan: error: protocol.tlx.weighting='weightd' is invalid: allowed: weighted, raw"]


def test_description_names_resolution_weighting_and_record():
    d = DEFAULT_FORM.description()
    assert (d.form, d.workload_measure, d.workload_name) == (
        "weighted-step5-scales", "wwl", "weighted workload (WWL)")
    assert "steps of 5" in d.sentence and "15 pairwise comparisons" in d.sentence
    r = RAW1.description()
    assert r.workload_measure == "raw_tlx" and "steps of 1" in r.sentence
    assert "no pairwise weighting" in r.sentence
    s = WWL_ONLY.description()
    assert s.record == "score" and "one weighted workload (WWL) per block" in s.sentence
    assert "continuous 0-100 line" in CONT.description().sentence


# -- forms ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("spec, good, bad, reason", [
    (DEFAULT_FORM, 55, 52, "mental: 52 is not a multiple of 5 (ratings are 0-100 in steps of 5)"),
    (RAW1, 52, 52.5, "mental: 52.5 is not a whole number (ratings are whole numbers 0-100)"),
    (CONT, 52.5, 100.5, "mental: 100.5 is out of range (ratings run 0 to 100)"),
])
def test_ratings_follow_the_declared_resolution(spec, good, bad, reason):
    picks = PICKS if spec.has_picks else ()
    form = TlxForm({**RATINGS, "mental": good}, picks, spec)
    assert form.ratings["mental"] == good and form.spec == spec
    with pytest.raises(TlxError) as info:
        TlxForm({**RATINGS, "mental": bad}, picks, spec)
    assert str(info.value) == reason


def test_raw_tlx_has_no_comparisons_and_score_only_forms_hold_only_their_score():
    raw = TlxForm(RATINGS, (), RAW1)
    assert raw.weights is None and raw.wwl is None and raw.raw_tlx == pytest.approx(45.0)
    with pytest.raises(TlxError, match="raw TLX .* has no pairwise comparisons"):
        TlxForm(RATINGS, PICKS, RAW1)
    wwl = TlxForm.score_only(54.2, WWL_ONLY)
    assert (wwl.wwl, wwl.raw_tlx, wwl.weights, dict(wwl.ratings)) == (54.2, None, None, {})
    with pytest.raises(TlxError, match="records only the block's weighted workload"):
        TlxForm(RATINGS, (), WWL_ONLY, 54.2)
    with pytest.raises(TlxError, match=r"^wwl: 101 is out of range"):
        TlxForm.score_only(101, WWL_ONLY)
    assert compare_forms(wwl, TlxForm.score_only(54.7, WWL_ONLY)) == [
        "wwl: entry 1 = 54.2, entry 2 = 54.7 (correct the wrong one with field=wwl)"]


def _typed(spec: TlxFormSpec, lines: list[str]):
    out = io.StringIO()
    form = run_form(np.random.default_rng(0), stdin=io.StringIO("\n".join(lines) + "\n"),
                    out=out, spec=spec)
    return form, out.getvalue()


def test_the_prompt_follows_the_form():
    # steps of 1, raw: 52 accepted, 52.5 refused and asked again; no pairs asked
    form, text = _typed(RAW1, ["52.5", "52", "20", "50", "30", "60", "40", "y"])
    assert "not accepted: '52.5' is not a whole number: ratings are whole numbers 0-100" in text
    assert form.ratings["mental"] == 52 and form.spec == RAW1 and "Pair 1" not in text
    assert form.raw_tlx == pytest.approx(42.0)
    # continuous, weighted: decimals accepted, then the 15 pairs
    form, text = _typed(CONT, ["42.5", "20", "50", "30", "60", "40.25"] + ["1"] * 15 + ["y"])
    assert form.ratings["mental"] == 42.5 and form.ratings["frustration"] == 40.25
    assert "decimals allowed" in text and "Pair 15 of 15" in text
    # score only: one number, re-asked when out of range
    form, text = _typed(WWL_ONLY, ["140", "54.2", "y"])
    assert "not accepted: 140.0 is out of range" in text
    assert form.wwl == 54.2 and "Mental" not in text
    form, text = _typed(WWL_ONLY, ["54.2", "c", "55.4", "n"])
    assert form is None and "discarded" in text


def test_paper_sheets_follow_the_form(tmp_path):
    def read(text, spec):
        p = tmp_path / "sheet.yaml"
        p.write_text(text)
        return read_paper_form(p, participant="P01", block=3, spec=spec)

    for form_id in FORM_IDS:  # each form's template is an empty sheet of that form
        spec = TlxFormSpec.from_id(form_id)
        filled = template(spec).replace("participant:", "participant: P01").replace(
            "block:", "block: 3")
        with pytest.raises(TlxError, match="(score|ratings.mental) is empty"):
            read(filled, spec)
        filled = filled.replace("score:", "score: 54.2")
        for k in ("mental", "physical", "temporal", "performance", "effort", "frustration"):
            filled = filled.replace(f"  {k}:\n", f"  {k}: 50\n")
        filled = "\n".join(line.replace(", ]", ", " + line.split("[")[1].split(",")[0] + "]")
                           if line.startswith("  - [") else line for line in filled.split("\n"))
        assert read(filled, spec).spec == spec
    raw = TlxForm(RATINGS, (), RAW1)
    assert read(paper_form_yaml(raw), RAW1) == raw
    weighted = paper_form_yaml(TlxForm(RATINGS, PICKS))
    with pytest.raises(TlxError, match="unknown key 'picks' .*the raw TLX \\(raw-step1-scales\\) "
                                       "has no pairwise comparisons"):
        read(weighted, RAW1)
    sheet = "format: nasa-tlx-paper/1\nscore: 54.2\n"
    assert read(sheet, WWL_ONLY).wwl == 54.2
    with pytest.raises(TlxError, match="unknown key 'picks' .*records only the block's "
                                       "weighted workload"):
        read(weighted, WWL_ONLY)
    with pytest.raises(TlxError, match="form is 'raw-step5-score'; the study's protocol declares "
                                       "the NASA-TLX form 'weighted-step5-score'"):
        read("format: nasa-tlx-paper/1\nform: raw-step5-score\nscore: 50\n", WWL_ONLY)
    with pytest.raises(TlxError, match=r"ratings.mental: 52.5 is not a whole number"):
        read(paper_form_yaml(TlxForm({**RATINGS, "mental": 52.5}, PICKS, CONT))
             .replace("form: weighted-continuous-scales\n", ""), TlxFormSpec(resolution="step1"))


# -- the synthetic response model ----------------------------------------------------------------
def test_the_response_model_answers_in_the_declared_form():
    obs = BlockObservations(3, 55.0, 4.0, 0.3, 0.6)
    traits = TlxResponseModel().traits(participant_rng(0, 1))
    default, _ = TlxResponseModel().respond(obs, traits, block_rng(0, 1, 3))
    same, _ = TlxResponseModel(form=DEFAULT_FORM).respond(obs, traits, block_rng(0, 1, 3))
    assert same == default and len(default.picks) == 15
    for form_id in FORM_IDS:
        spec = TlxFormSpec.from_id(form_id)
        form, _ = TlxResponseModel(form=spec).respond(obs, traits, block_rng(0, 1, 3))
        assert form.spec == spec  # TlxForm validated it against the form
        assert len(form.picks) == (15 if spec.has_picks else 0)
        if spec.per_scale and spec.step is None:
            assert all(round(v, 1) == v for v in form.ratings.values())
    score, _ = TlxResponseModel(form=WWL_ONLY).respond(obs, traits, block_rng(0, 1, 3))
    assert score.wwl == pytest.approx(default.wwl)  # what the full form gives, and only that


# -- the store -----------------------------------------------------------------------------------
def test_the_store_records_each_form_with_its_form_and_refuses_another(tmp_path):
    with StudyStore.open(tmp_path, "forms") as store:
        raw = start(store, "S01", RAW1)
        run_session(store, raw.id)
        assert store.tlx_form_spec(raw.id) == RAW1
        res = model_form(store, raw.id, 3)  # the model answers in the session's form
        row = store.tlx_forms(raw.id, 3)[0]
        assert res.status == "confirmed" and row["tlx_form"] == "raw-step1-scales"
        assert row["picks_json"] is None and row["w_mental"] is None and row["wwl"] is None
        with pytest.raises(StorageError, match="the form is a NASA-TLX form "
                                               "weighted-step5-scales; the session's protocol "
                                               "declares raw-step1-scales"):
            store.add_tlx(raw.id, 4, TlxForm(RATINGS, PICKS), source="cli",
                          entered_by="participant")
        assert store.tlx_forms(raw.id, 4) == []
        old = start(store, "S02", None)  # a session stored without a declared form
        run_session(store, old.id)
        assert store.tlx_form_spec(old.id) == DEFAULT_FORM
        model_form(store, old.id, 3)
        df = store.tlx_table()
        assert list(df.tlx_form) == ["raw-step1-scales", "weighted-step5-scales"]
        assert df["mental"].dtype == np.int64 and df["w_mental"].dtype == np.float64
        assert np.isnan(df.loc[0, "w_mental"]) and df.loc[1, "w_mental"] >= 0
        # the database itself refuses a rating off the row's grid
        with pytest.raises(sqlite3.IntegrityError):
            store.conn.execute("UPDATE tlx_forms SET mental = 52.5, raw_tlx = raw_tlx + 0.5 / 6 "
                               "WHERE id = ?", (row["id"],))


def test_score_only_double_entry_is_reconciled_and_corrected(tmp_path):
    with StudyStore.open(tmp_path, "wwl") as store:
        s = start(store, "P01", WWL_ONLY, synthetic=False)
        run_session(store, s.id)
        store.add_tlx(s.id, 3, TlxForm.score_only(54.2, WWL_ONLY), source="file", entry=1,
                      entered_by="AB")
        res = store.add_tlx(s.id, 3, TlxForm.score_only(45.2, WWL_ONLY), source="file",
                            entry=2, entered_by="CD")
        assert res.status == "mismatch" and res.mismatches == (
            "wwl: entry 1 = 54.2, entry 2 = 45.2 (correct the wrong one with field=wwl)",)
        with pytest.raises(StorageError, match="changes wwl"):
            store.correct_tlx(s.id, 3, 2, "mental", 50, reason="x", actor="AB")
        res = store.correct_tlx(s.id, 3, 2, "wwl", "54.2", reason="sheet says 54.2",
                                actor="AB")
        assert res.status == "confirmed"
        df = store.tlx_table()
        assert df.loc[0, "wwl"] == 54.2 and np.isnan(df.loc[0, "mental"])
        assert [(r["old_value"], r["new_value"]) for r in store.audit_log("tlx_forms")
                if r["field"] == "wwl"] == [(45.2, 54.2)]


def test_a_study_recorded_before_forms_were_declared_opens_as_the_default_form(tmp_path):
    """A schema-v2 database holding a form: on open it is migrated, its row keeps its id and
    values and reads as the default form, and the audit log still matches every row."""
    from study.storage import schema as S
    from study.storage.database import migrate
    from study.storage.verification import audit_problems

    path = tmp_path / "old" / "study.sqlite"
    path.parent.mkdir()
    v2 = sqlite3.connect(path, isolation_level=None)
    assert migrate(v2, path, S.MIGRATIONS[:2]) == 2
    form = TlxForm(RATINGS, PICKS)
    w = form.weights
    v2.executescript(f"""
        BEGIN;
        INSERT INTO study VALUES (1, 'old', '2026-01-01T00:00:00.000Z', 'v');
        INSERT INTO participants VALUES (1, 'S01', 0, 1, '{{}}', '[]',
                                         'not_applicable_synthetic', NULL, 't');
        INSERT INTO sessions (id, participant_id, number, protocol, study_seed, config_json,
                              plan_json, code_version, started_at, status)
            VALUES (1, 1, 1, 'seed', 0, '{{}}', '{{}}', 'v', 't', 'running');
        INSERT INTO blocks VALUES (1, 1, 3, 'test', 'unassisted', 3, 1, 0.0);
        INSERT INTO tlx_forms (id, session_id, block_id, block, entry, {", ".join(KEYS)},
                               picks_json, {", ".join("w_" + k for k in KEYS)}, wwl, raw_tlx,
                               entered_by, entered_at, source, model_output, status)
            VALUES (7, 1, 1, 3, 1, {", ".join(str(RATINGS[k]) for k in KEYS)},
                    '{json.dumps([p.to_dict() for p in form.picks])}',
                    {", ".join(str(w[k]) for k in KEYS)}, {form.wwl!r}, {form.raw_tlx!r},
                    'participant', 't', 'cli', 0, 'confirmed');
        COMMIT;""")
    v2.row_factory = sqlite3.Row
    before = dict(v2.execute("SELECT * FROM tlx_forms").fetchone())
    v2.close()
    with StudyStore.open(tmp_path, "old") as store:
        assert store.schema_version == S.LATEST_VERSION >= 3
        (row,) = store.tlx_forms(1, 3)
        assert row["tlx_form"] == "weighted-step5-scales" and row["id"] == 7
        assert {k: row[k] for k in before} == before
        assert audit_problems(store.db) == []
        assert store.tlx_form_spec(1) == DEFAULT_FORM
        assert store.tlx_table().loc[0, "wwl"] == pytest.approx(form.wwl)
        n_audit = len(store.audit_log("tlx_forms"))
    with StudyStore.open(tmp_path, "old") as store:  # opened again: nothing changes
        assert len(store.audit_log("tlx_forms")) == n_audit == 1


def test_study_tlx_validates_against_the_studys_form_and_keeps_what_is_recorded(tmp_path):
    root = tmp_path / "studies"
    sheet = tmp_path / "sheet1.yaml"
    sheet.write_text(paper_form_yaml(TlxForm({**RATINGS, "mental": 52}, (), RAW1)))
    with StudyStore.open(root, "s1") as store:
        s = start(store, "P01", RAW1, synthetic=False)
        run_session(store, s.id)
        store.add_tlx(s.id, 3, read_paper_form(sheet, spec=store.tlx_form_spec(s.id)),
                      source="file", entry=1, entered_by="AB")
        assert "form: raw-step1-scales" in template(store.tlx_form_spec())
    args = ("tlx", f"storage.root={root}", "study=s1", "participant=P01")
    off = tmp_path / "sheet2.yaml"
    off.write_text(sheet.read_text().replace("mental: 52", "mental: 52.5"))
    r = study_cli(*args, "block=3", f"file={off}", "entry=2", "entered_by=CD")
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        f"study tlx: error: {off}: ratings.mental: 52.5 is not a whole number (ratings are "
        "whole numbers 0-100)"]
    r = study_cli(*args, "block=4", "allow_piped_input=true",
                  input="\n".join(["52.5", "52", "20", "50", "30", "60", "40", "y"]) + "\n")
    assert r.returncode == 0, r.stderr
    assert "Pair 1" not in r.stdout and "saved: P01 block 4, raw TLX 42.00" in r.stdout
    with StudyStore.open(root, "s1", create=False) as store:
        (entry1,) = store.tlx_forms(s.id, 3)  # the refused entry 2 took nothing away
        assert (entry1["entry"], entry1["status"], entry1["mental"]) == (1, "pending", 52)
        (prompt,) = store.tlx_forms(s.id, 4)
        assert prompt["tlx_form"] == "raw-step1-scales" and prompt["raw_tlx"] == 42.0


# -- the session runner ---------------------------------------------------------------------------
class _Player:
    """Plays every trial as a success without the simulator (the runner records it as real)."""

    def play(self, trial):
        from harness_helpers import fake_result

        return fake_result(trial.episode, completion_time_s=30.0 + trial.seq), True

    def close(self):
        pass


def _run_cfg(tmp_path, participant, *overrides):
    """`study run`'s config for two one-trial test blocks, each followed by a form."""
    return to_object(compose("run", [
        "study=s", f"participant={participant}", f"storage.root={tmp_path}",
        "protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:true},"
        "{phase:test,condition:assisted_oracle,trials:1,tlx:true}]", *overrides]), "run")


def _run(tmp_path, participant, *overrides, answers=()):
    from study.session.runner import run_participant

    cfg = _run_cfg(tmp_path, participant, *overrides)
    it = iter(answers)

    def ask(prompt=""):
        a = next(it, None)
        if a is None:
            raise EOFError
        return a

    return run_participant(cfg, player=lambda *a: _Player(), ask=ask, out=io.StringIO())


def test_a_session_takes_its_forms_in_the_protocols_form(tmp_path):
    person = ["operator=keyboard", "consent=confirmed", "+metadata.age_band=18-24",
              "+metadata.handedness=right", "+metadata.surgical_experience=none",
              "+metadata.teleoperation_experience=none"]
    raw = ["protocol.tlx.weighting=raw", "protocol.tlx.resolution=continuous"]
    form = ["42.5", "20", "50", "30", "60", "40", "y"]  # six ratings, no pairs
    res = _run(tmp_path / "person", "P01", *person, *raw, answers=form + form)
    assert res["trials_run"] == 2
    with StudyStore.open(tmp_path / "person", "s", create=False) as store:
        tlx = store.tlx_table()
    assert list(tlx.tlx_form) == ["raw-continuous-scales"] * 2 and list(tlx.mental) == [42.5] * 2
    assert tlx.wwl.isna().all() and tlx.raw_tlx.iloc[0] == pytest.approx(242.5 / 6)
    _run(tmp_path / "synthetic", "S01", "protocol.tlx.record=score")  # the response model
    with StudyStore.open(tmp_path / "synthetic", "s", create=False) as store:
        tlx = store.tlx_table()
    assert set(tlx.tlx_form) == {"weighted-step5-score"} and tlx.mental.isna().all()
    assert tlx.wwl.between(0, 100).all() and tlx.model_output.all()


def test_a_study_whose_protocol_was_stored_without_a_form_takes_more_participants(tmp_path):
    """Its first session's protocol has no ``tlx``: the runner reads it as the default form, the
    form the same protocol composes today, so the study goes on."""
    cfg = _run_cfg(tmp_path, "S01")
    stored = {k: v for k, v in json.loads(json.dumps(asdict(cfg.protocol), default=str)).items()
              if k != "tlx"}
    with StudyStore.open(tmp_path, "s") as store:
        p = store.enroll_participant("S01", synthetic=True)
        plan = make_plan(cfg.protocol, p.index, plan_rng(0, p.index), participant="S01",
                         study_seed=0)
        store.start_session("S01", plan, config={"protocol": stored})
    res = _run(tmp_path, "S02")
    assert res["trials_run"] == 2
