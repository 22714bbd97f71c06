"""NASA-TLX: scoring, the real prompt loop (bad entries re-prompted, end of input saves nothing),
paper forms with double data entry, corrections in the audit log, the synthetic response model."""
from __future__ import annotations

import inspect
import io
import sqlite3

import numpy as np
import pytest
from harness_helpers import enroll_and_start, run_session, study_cli

from study.session.model_forms import model_form
from study.storage import StorageError, StudyStore
from study.tlx import (KEYS, PAIRS, SUBSCALES, BlockObservations, Pick, TlxError, TlxForm,
                       TlxResponseModel, block_rng, compare_forms, paper_form_yaml,
                       participant_rng, presentation, presentation_rng, read_paper_form, run_form)

RANK = ["mental", "effort", "temporal", "performance", "frustration", "physical"]
RATINGS = {"mental": 70, "physical": 20, "temporal": 50, "performance": 30, "effort": 60,
           "frustration": 40}


def ranked_picks(order=None) -> tuple[Pick, ...]:
    """Picks where the higher-ranked scale always wins: weights 5, 4, 3, 2, 1, 0 by RANK."""
    pairs = order or list(PAIRS)
    return tuple(Pick(i, a, b, min(a, b, key=RANK.index)) for i, (a, b) in enumerate(pairs, 1))


def answers_for(rng_seed_args, ratings=RATINGS) -> list[str]:
    shown = presentation(presentation_rng(*rng_seed_args))
    return ([str(ratings[k]) for k in KEYS]
            + ["1" if RANK.index(a) < RANK.index(b) else "2" for a, b in shown] + ["y"])


def test_subscales_follow_the_manual():
    assert [s.name for s in SUBSCALES] == ["Mental Demand", "Physical Demand", "Temporal Demand",
                                           "Performance", "Effort", "Frustration"]
    perf = SUBSCALES[3]
    assert (perf.low, perf.high) == ("Good", "Poor")
    assert all((s.low, s.high) == ("Low", "High") for s in SUBSCALES if s.key != "performance")
    assert len(PAIRS) == 15 and len({frozenset(p) for p in PAIRS}) == 15


def test_wwl_of_a_hand_computed_form():
    form = TlxForm(RATINGS, ranked_picks())
    assert dict(form.weights) == {"mental": 5, "effort": 4, "temporal": 3, "performance": 2,
                                  "frustration": 1, "physical": 0}
    # (5*70 + 0*20 + 3*50 + 2*30 + 4*60 + 1*40) / 15 = 840 / 15
    assert form.wwl == pytest.approx(56.0)
    assert form.raw_tlx == pytest.approx(45.0)  # 270 / 6


@pytest.mark.parametrize("bad, reason", [
    (105, "out of range"), (-5, "out of range"), (47, "multiple of 5"), (52.5, "whole"),
    ("50", "not a rating"), (None, "not a rating"), (True, "not a rating"),
])
def test_form_values_are_checked(bad, reason):
    with pytest.raises(TlxError, match=reason):
        TlxForm({**RATINGS, "effort": bad}, ranked_picks())


def test_incomplete_or_inconsistent_picks_are_rejected():
    picks = list(ranked_picks())
    with pytest.raises(TlxError, match="incomplete"):
        TlxForm(RATINGS, tuple(picks[:-1]))
    p = picks[0]
    with pytest.raises(TlxError, match="not in its pair"):
        TlxForm(RATINGS, (Pick(p.order, p.left, p.right, "frustration"), *picks[1:]))
    with pytest.raises(TlxError, match="already appears"):
        TlxForm(RATINGS, (*picks[:-1], Pick(15, p.left, p.right, p.chosen)))


def test_presentation_is_random_but_seeded():
    a = presentation(np.random.default_rng(1))
    assert a == presentation(np.random.default_rng(1))
    assert a != presentation(np.random.default_rng(2))
    assert {frozenset(p) for p in a} == {frozenset(p) for p in PAIRS}
    assert a != list(PAIRS)  # shuffled
    assert any((x, y) not in PAIRS for x, y in a)  # some sides swapped


def test_prompt_loop_rejects_each_kind_of_bad_entry():
    seed = (0, 0, 3)
    good = answers_for(seed)
    bad_ratings = ["", "abc", "105", "-5", "47", "5.5", "  "]
    lines = bad_ratings + good[:6] + ["3", "", "maybe"] + good[6:-1] + ["perhaps", "y"]
    out = io.StringIO()
    form = run_form(presentation_rng(*seed), stdin=io.StringIO("\n".join(lines) + "\n"), out=out)
    text = out.getvalue()
    for reason in ("empty entry", "is not a number", "out of range", "not a multiple of 5",
                   "not a whole number", "type 1 or 2", "is not an answer",
                   "type y to save"):
        assert reason in text, reason
    assert text.count("not accepted") == len(bad_ratings) + 3 + 1
    assert form is not None
    assert dict(form.ratings) == RATINGS and form.wwl == pytest.approx(56.0)
    assert "Summary" in text and "WWL" in text


def test_prompt_loop_end_of_input_and_discard_save_nothing():
    seed = (0, 0, 3)
    good = answers_for(seed)
    for cut in (0, 3, 6, 12, len(good) - 1):
        out = io.StringIO()
        assert run_form(presentation_rng(*seed), stdin=io.StringIO("\n".join(good[:cut])),
                        out=out) is None
        assert "not saved" in out.getvalue()
    out = io.StringIO()
    assert run_form(presentation_rng(*seed), stdin=io.StringIO("\n".join(good[:-1] + ["n"])),
                    out=out) is None
    assert "discarded" in out.getvalue()

    def interrupt(prompt):
        raise KeyboardInterrupt

    assert run_form(presentation_rng(*seed), ask=interrupt, out=io.StringIO()) is None


def test_prompt_loop_can_change_a_rating_before_saving():
    seed = (0, 0, 3)
    good = answers_for(seed)
    lines = good[:-1] + ["2", "bad", "35", "y"]  # change Physical Demand to 35
    form = run_form(presentation_rng(*seed), stdin=io.StringIO("\n".join(lines)),
                    out=io.StringIO())
    assert form.ratings["physical"] == 35


@pytest.fixture
def finished(tmp_path):
    """A study whose person participant P01 has done all 12 trials (no forms yet)."""
    root = tmp_path / "studies"
    store = StudyStore.open(root, "s1")
    p, session = enroll_and_start(store, "P01", synthetic=False)
    run_session(store, session.id)
    store.finish_session(session.id)
    yield root, store, session
    store.close()


def _tlx_args(root, *extra):
    return ("tlx", f"storage.root={root}", "study=s1", "participant=P01", *extra)


def test_tlx_verb_at_the_prompt(finished):
    root, store, session = finished
    good = answers_for((0, session.participant_index, 3))
    r = study_cli(*_tlx_args(root, "block=3", "allow_piped_input=true"),
                  input="\n".join(["seventy"] + good) + "\n")
    assert r.returncode == 0, r.stderr
    assert "not accepted" in r.stdout and "saved" in r.stdout
    (form,) = store.tlx_forms(session.id, 3)
    assert form["source"] == "cli" and form["status"] == "confirmed" and form["entry"] == 1
    assert form["wwl"] == pytest.approx(56.0)
    assert form["entered_by"] == "participant"
    # a second form for the same block is refused, before any question
    r = study_cli(*_tlx_args(root, "block=3", "allow_piped_input=true"), input="\n".join(good))
    assert r.returncode == 2 and "already has a NASA-TLX form" in r.stderr
    assert "Mental" not in r.stdout
    # a block without a form
    r = study_cli(*_tlx_args(root, "block=1", "allow_piped_input=true"), input="")
    assert r.returncode == 2 and "takes no NASA-TLX form" in r.stderr


def test_tlx_verb_end_of_input_and_no_terminal(finished):
    root, store, session = finished
    good = answers_for((0, session.participant_index, 4))
    r = study_cli(*_tlx_args(root, "block=4", "allow_piped_input=true"),
                  input="\n".join(good[:10]))
    assert r.returncode == 2 and "not saved" in r.stderr
    assert "Traceback" not in r.stderr
    assert store.tlx_forms(session.id, 4) == []
    r = study_cli(*_tlx_args(root, "block=4"), input="\n".join(good))
    assert r.returncode == 2 and "not a terminal" in r.stderr
    assert store.tlx_forms(session.id, 4) == []


def test_paper_double_entry_mismatch_and_resolution(finished, tmp_path):
    root, store, session = finished
    form = TlxForm(RATINGS, ranked_picks(presentation(np.random.default_rng(5))))
    sheet1 = tmp_path / "sheet1.yaml"
    sheet1.write_text(paper_form_yaml(form, participant="P01", block=3))
    p4 = form.picks[3]
    typo = form.with_rating("mental", 75).with_pick(4, p4.left if p4.chosen == p4.right
                                                    else p4.right)
    sheet2 = tmp_path / "sheet2.yaml"
    sheet2.write_text(paper_form_yaml(typo, participant="P01", block=3))
    assert len(compare_forms(form, typo)) == 2

    r = study_cli(*_tlx_args(root, "block=3", f"file={sheet1}", "entry=1"))
    assert r.returncode == 2 and "entered_by" in r.stderr
    r = study_cli(*_tlx_args(root, "block=3", f"file={sheet1}", "entry=1", "entered_by=AB"))
    assert r.returncode == 0, r.stderr
    assert "counts once entry 2" in r.stdout
    assert store.tlx_table().empty  # a single entry does not count
    r = study_cli(*_tlx_args(root, "block=3", f"file={sheet1}", "entry=1", "entered_by=AB"))
    assert r.returncode == 2 and "already recorded" in r.stderr
    r = study_cli(*_tlx_args(root, "block=3", f"file={sheet2}", "entry=2", "entered_by=CD"))
    assert r.returncode == 0, r.stderr
    assert "differ (2)" in r.stdout and "mental: entry 1 = 70, entry 2 = 75" in r.stdout
    assert {f["status"] for f in store.tlx_forms(session.id, 3)} == {"mismatch"}
    assert store.tlx_table().empty
    st = study_cli("status", f"storage.root={root}", "study=s1")
    assert "NASA-TLX unresolved: block 3: entries 1 and 2 differ in 2 value(s)" in st.stdout
    assert "NASA-TLX missing for block(s) 4" in st.stdout

    # resolve against the paper original: fix entry 2's two values
    r = study_cli("correct", f"storage.root={root}", "study=s1", "target=tlx", "participant=P01",
                  "block=3", "entry=2", "field=mental", "value=70",
                  "reason='typo, checked against the sheet'", "by=AB")
    assert r.returncode == 0, r.stderr
    assert "still differs" in r.stdout
    res = store.correct_tlx(session.id, 3, 2, "pick4", form.picks[3].chosen,
                            reason="checked against the sheet", actor="AB")
    assert res.status == "confirmed" and res.mismatches == ()
    df = store.tlx_table()
    assert len(df) == 1 and df.loc[0, "wwl"] == pytest.approx(56.0) and df.loc[0, "entry"] == 1
    log = [r for r in store.audit_log("tlx_forms") if r["field"] == "mental"]
    assert [(r["old_value"], r["new_value"], r["actor"]) for r in log] == [(75, 70, "AB")]
    assert log[0]["reason"] == "typo, checked against the sheet" and log[0]["at"]


def test_paper_form_file_errors_name_the_problem(tmp_path):
    form = TlxForm(RATINGS, ranked_picks())
    text = paper_form_yaml(form, participant="P01", block=3)
    cases = [
        (text.replace("mental: 70", "mental: 72"), "ratings.mental: 72 is not a multiple of 5"),
        (text.replace("effort: 60", "efort: 60"), "ratings.efort: not a subscale"),
        (text.replace("format: nasa-tlx-paper/1", "format: other"), "format is 'other'"),
        (text + "notes: x\n", "unknown key 'notes'"),
        ("\n".join(text.splitlines()[:-1]) + "\n", "picks has 14 entries"),
        (text.replace("[mental, physical, mental]", "[mental, physical, effort]"),
         "not in its pair"),
        (text + "  - [a\n", "not valid YAML"),
    ]
    for i, (bad, needle) in enumerate(cases):
        p = tmp_path / f"f{i}.yaml"
        p.write_text(bad)
        with pytest.raises(TlxError, match=None) as info:
            read_paper_form(p)
        assert needle in str(info.value), (needle, str(info.value))
    p = tmp_path / "ok.yaml"
    p.write_text(text)
    assert read_paper_form(p, participant="P01", block=3) == form
    with pytest.raises(TlxError, match="participant 'P01', not 'P02'"):
        read_paper_form(p, participant="P02")


def test_response_model_sees_only_observations():
    params = inspect.signature(TlxResponseModel.respond).parameters
    assert list(params) == ["self", "obs", "traits", "rng"]
    assert "condition" not in {f for f in BlockObservations.__dataclass_fields__}
    model = TlxResponseModel()
    fast = BlockObservations(3, 45.0, 2.0, 0.0, 0.0)
    slow = BlockObservations(3, 90.0, 9.0, 0.5, 1.0)
    wwl = {"fast": [], "slow": []}
    for i in range(200):
        traits = model.traits(participant_rng(0, i))
        ef, es = model.expected_ratings(fast, traits), model.expected_ratings(slow, traits)
        assert all(es[k] > ef[k] for k in KEYS)
        for name, obs in (("fast", fast), ("slow", slow)):
            form, prov = model.respond(obs, traits, block_rng(0, i, 3))
            wwl[name].append(form.wwl)
            assert prov["model"] == "tlx-response-model" and prov["observations"]["n_trials"] == 3
    assert np.mean(wwl["slow"]) > np.mean(wwl["fast"]) + 10
    assert 25 < np.mean(wwl["fast"]) < 70
    # deterministic from the seeds
    t = model.traits(participant_rng(4, 1))
    assert model.respond(fast, t, block_rng(4, 1, 3)) == model.respond(fast, t, block_rng(4, 1, 3))


def test_model_forms_are_marked_and_only_for_synthetic_participants(tmp_path):
    store = StudyStore.open(tmp_path, "s2")
    model = TlxResponseModel()
    for code, synthetic in (("S01", True), ("P02", False)):
        p, session = enroll_and_start(store, code, synthetic=synthetic)
        run_session(store, session.id)
        obs = store.block_observations(session.id, 3)
        assert obs.n_trials == 3 and obs.mean_completion_time_s == pytest.approx(48.0)
        form, prov = model.respond(obs, model.traits(participant_rng(0, p.index)),
                                   block_rng(0, p.index, 3))
        if synthetic:
            store.add_tlx(session.id, 3, form, source="model", entered_by="model",
                          model_info=prov)
        else:
            with pytest.raises(StorageError, match="synthetic participants only"):
                store.add_tlx(session.id, 3, form, source="model", entered_by="model",
                              model_info=prov)
    _, s3 = enroll_and_start(store, "S03")
    run_session(store, s3.id)
    res = model_form(store, s3.id, 4)
    assert res.status == "confirmed"
    df = store.tlx_table()
    assert list(df["participant"]) == ["S01", "S03"]
    assert bool(df.loc[0, "model_output"]) and bool(df.loc[0, "synthetic"])
    assert df.loc[0, "source"] == "model"
    # the database itself refuses a model form without provenance
    with pytest.raises(sqlite3.IntegrityError):
        store.conn.execute("UPDATE tlx_forms SET model_output = 0 WHERE id = 1")


def test_tlx_verb_never_prompts_in_a_multirun_job(finished, tmp_path):
    root, store, session = finished
    r = study_cli(*_tlx_args(root, "block=3", "allow_piped_input=true"), "--multirun",
                  cwd=tmp_path, input="\n".join(answers_for((0, session.participant_index, 3))))
    assert r.returncode == 2
    assert "never does so inside a --multirun job" in r.stderr
    assert store.tlx_forms(session.id, 3) == []


def test_the_paper_template_is_empty_and_refused_unfilled(tmp_path):
    from study.tlx.paper import template

    p = tmp_path / "t.yaml"
    p.write_text(template())
    with pytest.raises(TlxError, match=r"participant is empty: fill it in"):
        read_paper_form(p, participant="P01", block=3)
    text = template().replace("participant:", "participant: P01").replace("block:", "block: 3")
    p.write_text(text)
    with pytest.raises(TlxError, match=r"^[^\n]*ratings\.mental is empty[^\n]*$"):
        read_paper_form(p, participant="P01", block=3)
    for k in ("mental", "physical", "temporal", "performance", "effort", "frustration"):
        text = text.replace(f"  {k}:\n", f"  {k}: 50\n")
    p.write_text(text)
    with pytest.raises(TlxError, match=r"picks\[1\] has no circled entry"):
        read_paper_form(p, participant="P01", block=3)
    import re
    p.write_text(re.sub(r"- \[(\w+), (\w+), \]", r"- [\1, \2, \1]", text))
    form = read_paper_form(p, participant="P01", block=3)
    assert sum(form.weights.values()) == 15


def test_a_double_entry_mismatch_names_the_field_to_correct():
    from study.tlx.scales import compare_forms

    a = TlxForm(RATINGS, ranked_picks())
    p4 = next(p for p in a.picks if p.order == 4)
    other = p4.right if p4.chosen == p4.left else p4.left
    b = a.with_pick(4, other).with_rating("mental", 75)
    lines = compare_forms(a, b)
    assert "mental: entry 1 = 70, entry 2 = 75 (correct the wrong one with field=mental)" in lines
    assert any(x.startswith(f"pair {p4.left} / {p4.right}: entry 1 picked {p4.chosen}")
               and "field=pick4 for entry 1, field=pick4 for entry 2" in x for x in lines), lines
