"""The validators behind ``study import``: each kind of bad row is rejected with one line naming
its row number and value; the first bad row is the one reported; nothing is modified."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.schema import (CONDITIONS, STATISTICS_COLUMNS, TLX_COLUMNS, TRIAL_COLUMNS,
                             SchemaError, empty_statistics, validate_study, validate_tlx,
                             validate_trials)
from analysis_testdata import seed_tlx, seed_trials


def test_constants_match_design():
    assert TRIAL_COLUMNS == ("study", "participant", "session", "block", "phase", "condition",
                             "trial", "attempt", "peg_from", "peg_to", "outcome", "reason",
                             "completion_time_s", "synthetic", "trial_file")
    assert STATISTICS_COLUMNS == ("outcome", "family", "test", "n", "mean_unassisted",
                                  "mean_assisted", "mean_diff", "ci_low", "ci_high", "statistic",
                                  "df", "p", "p_holm", "effect_size", "effect_name")
    assert TLX_COLUMNS[:4] == ("study", "participant", "block", "condition")
    assert TLX_COLUMNS[-4:] == ("wwl", "raw_tlx", "entry", "synthetic")
    assert len(TLX_COLUMNS) == 4 + 6 + 6 + 4
    assert (set(CONDITIONS)
            == {"unassisted", "assisted", "assisted_oracle", "placebo", "wrong_target"})
    assert list(empty_statistics().columns)[:15] == list(STATISTICS_COLUMNS)


def test_valid_tables_pass_and_are_not_modified(trials4, tlx4):
    before_t, before_f = trials4.copy(), tlx4.copy()
    t, f = validate_study(trials4, tlx4)
    pd.testing.assert_frame_equal(trials4, before_t)
    pd.testing.assert_frame_equal(tlx4, before_f)
    assert len(t) == len(trials4) and len(f) == len(tlx4)
    assert t["block"].dtype == np.int64 and t["synthetic"].dtype == bool
    assert f["w_mental"].dtype == np.int64


def _bad_trials(row: int, **change) -> pd.DataFrame:
    t = seed_trials()
    for k, v in change.items():
        t[k] = t[k].astype(object)
        t.loc[row - 1, k] = v
    return t


@pytest.mark.parametrize("column, value, words", [
    ("condition", "asisted", "condition 'asisted' is not one of unassisted"),
    ("phase", "training", "phase 'training' is not one of familiarisation, test"),
    ("outcome", "crashed", "outcome 'crashed' is not one of success, failed, aborted"),
    ("reason", "", "reason is empty"),
    ("block", -1, "block -1 is below 1"),
    ("trial", 1.5, "trial 1.5 is not a whole number"),
    ("session", "one", "session 'one' is not a number"),
    ("completion_time_s", np.nan, "missing for a success"),
    ("completion_time_s", -3.0, "completion_time_s -3.0 is below 0"),
    ("synthetic", "maybe", "synthetic 'maybe' is not true or false"),
    ("participant", None, "participant is empty"),
    ("peg_to", None, "peg_to is empty"),
    ("peg_from", "abc", "peg_from 'abc' is not a number"),
    ("peg_to", -7, "peg_to -7 is below 0; allowed: 0 to 63"),
    ("peg_from", 1e400, "peg_from inf is not finite"),
    ("attempt", 0, "attempt 0 is below 1"),
    ("reason", "timeout", "reason 'timeout' is not a reason for outcome 'success'; allowed: "
                          "completed"),
    ("session", 1e20, "session 1e+20 is above 1000000"),
    ("trial", 2 ** 63, "is above 1000000"),
    ("completion_time_s", 1e308, "completion_time_s 1e+308 is above 86400"),
])
def test_trials_bad_row_named(column, value, words):
    t = _bad_trials(7, **{column: value})
    with pytest.raises(SchemaError) as e:
        validate_trials(t)
    msg = str(e.value)
    assert msg.startswith("trials row 7: "), msg
    assert words in msg, msg
    assert "\n" not in msg
    assert isinstance(e.value, ValueError) and e.value.row == 7


def test_trials_duplicate_names_both_rows():
    t = seed_trials()
    t = pd.concat([t, t.iloc[[4]]], ignore_index=True)
    with pytest.raises(SchemaError,
                       match=rf"trials row {len(t)}: duplicate trial .*already in row 5"):
        validate_trials(t)


def test_trials_block_with_two_conditions():
    t = _bad_trials(9)  # participant A block 3 rows 7-9 are unassisted
    t.loc[8, "condition"] = "assisted"
    with pytest.raises(SchemaError, match=r"trials row 9: condition 'assisted' differs from "
                       r"'unassisted' in row 7"):
        validate_trials(t)


def test_trials_first_bad_row_reported_and_all_counted():
    t = _bad_trials(12, condition="nope")
    t.loc[4, "outcome"] = "meh"          # row 5
    t.loc[19, "phase"] = "warmup"        # row 20
    with pytest.raises(SchemaError) as e:
        validate_trials(t)
    assert str(e.value).startswith("trials row 5: outcome 'meh'")
    assert "(and 2 more problems)" in str(e.value)
    assert [p[0] for p in e.value.problems] == [5, 12, 20]


def test_trials_missing_column():
    with pytest.raises(SchemaError, match="trials: missing column.* attempt"):
        validate_trials(seed_trials().drop(columns=["attempt"]))


def test_trials_failed_may_lack_time_and_optional_columns_checked():
    t = _bad_trials(3, outcome="failed", reason="timeout", completion_time_s=np.nan)
    validate_trials(t)  # a failure need not have a time
    t["drops"] = 0
    t.loc[5, "drops"] = -1
    with pytest.raises(SchemaError, match="trials row 6: drops -1 is below 0"):
        validate_trials(t)


def test_synthetic_accepts_csv_words():
    t = seed_trials()
    t["synthetic"] = ["TRUE", "false", "1", "0"] * (len(t) // 4)
    assert validate_trials(t)["synthetic"].tolist()[:4] == [True, False, True, False]


def _bad_tlx(row: int, **change) -> pd.DataFrame:
    f = seed_tlx()
    for k, v in change.items():
        f[k] = f[k].astype(object)
        f.loc[row - 1, k] = v
    return f


@pytest.mark.parametrize("change, words", [
    (dict(mental=105.0), "mental 105.0 is above 100; allowed: 0 to 100"),
    (dict(effort=-5.0), "effort -5.0 is below 0"),
    (dict(physical=52.0), "physical 52.0 is not a multiple of 5"),
    (dict(w_mental=6), "w_mental 6 is above 5"),
    (dict(w_effort=2.5), "w_effort 2.5 is not a whole number"),
    (dict(condition="wrong"), "condition 'wrong' is not one of"),
    (dict(entry=""), "entry is empty"),
    (dict(entry=3), "entry '3' is not one of 1, 2"),
    (dict(block=0), "block 0 is below 1"),
    (dict(synthetic="perhaps"), "synthetic 'perhaps' is not true or false"),
])
def test_tlx_bad_row_named(change, words):
    with pytest.raises(SchemaError) as e:
        validate_tlx(_bad_tlx(3, **change))
    assert str(e.value).startswith("tlx row 3: "), str(e.value)
    assert words in str(e.value), str(e.value)


def test_tlx_weights_must_sum_to_15():
    # 5 4 3 2 1 1 = 16; wwl then mismatches too, weights come first
    f = _bad_tlx(2, w_frustration=1)
    with pytest.raises(SchemaError, match="tlx row 2: weights sum to 16, not 15"):
        validate_tlx(f)


def test_tlx_impossible_tallies_rejected():
    # 5,5,5,0,0,0 sums to 15 but three scales cannot each win all five of their comparisons
    f = seed_tlx()
    for w, v in zip(["w_mental", "w_physical", "w_temporal", "w_performance", "w_effort",
                     "w_frustration"],
                    [5, 5, 5, 0, 0, 0]):
        f.loc[3, w] = v
    f.loc[3, "wwl"] = (f.loc[3, ["mental", "physical", "temporal"]].sum() * 5) / 15
    with pytest.raises(SchemaError, match=r"tlx row 4: weights \[5, 5, 5, 0, 0, 0\] cannot come "
                       r"from 15 pairwise"):
        validate_tlx(f)


def test_tlx_wwl_and_raw_must_match():
    f = seed_tlx()
    good = f.loc[4, "wwl"]
    f.loc[4, "wwl"] = good + 1.0
    with pytest.raises(SchemaError, match=rf"tlx row 5: wwl {good + 1:g} does not match "
                       rf"sum\(w x r\) / 15 = {good:.3f}"):
        validate_tlx(f)
    f.loc[4, "wwl"] = round(good, 1)  # rounded to one decimal: accepted
    validate_tlx(f)
    f.loc[1, "raw_tlx"] = 10.0
    with pytest.raises(SchemaError,
                       match="tlx row 2: raw_tlx 10 does not match the mean of the six ratings"):
        validate_tlx(f)


def test_tlx_duplicate_form():
    f = pd.concat([seed_tlx(), seed_tlx().iloc[[0]]], ignore_index=True)
    with pytest.raises(SchemaError, match=r"tlx row 9: duplicate form .*already in row 1"):
        validate_tlx(f)


def test_study_cross_check(trials4, tlx4):
    f = tlx4.copy()
    f.loc[2, "block"] = 9
    with pytest.raises(SchemaError,
                       match="tlx row 3: form for participant 'B' block 9 has no trials"):
        validate_study(trials4, f)
    f = tlx4.copy()
    f.loc[0, "condition"] = "assisted"
    with pytest.raises(SchemaError, match=r"tlx row 1: condition 'assisted' differs from the "
                       r"block's trials \(unassisted\)"):
        validate_study(trials4, f)


def test_two_rows_naming_the_same_trial_file_are_refused():
    t = _bad_trials(3)
    t.loc[4, "trial_file"] = t.loc[2, "trial_file"] = "trials/P01/s01-b01-t01-a1.trial.zip"
    with pytest.raises(SchemaError, match="trials row 5: trial_file 'trials/P01/s01-b01-t01-a1"
                                          ".trial.zip' is already named in row 3"):
        validate_trials(t)
