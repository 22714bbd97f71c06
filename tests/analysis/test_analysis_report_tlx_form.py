"""The report says which NASA-TLX form its workload figures come from, and analyses that form's
workload: the seed's Table IV as a per-block WWL form, and a raw-TLX study whose primary
workload outcome is the raw TLX."""
import pandas as pd
import pytest
from analysis_testdata import SEED_WWL, seed_tlx, seed_trials

from analysis.report import write_report

PROV = {"study": "s", "protocol": "seed", "code_version": "test", "segmenter_model": "none"}


def _score_only(form: str) -> pd.DataFrame:
    rows = []
    for p, (u, a) in SEED_WWL.items():
        for block, condition, value in ((3, "unassisted", u), (4, "assisted", a)):
            rows.append(dict(study="s", participant=p, block=block, condition=condition,
                             wwl=value, entry="1", synthetic=False, tlx_form=form))
    return pd.DataFrame(rows)


def _statistics(out):
    return pd.read_csv(out / "data" / "statistics.csv")


def test_a_per_block_wwl_form_is_named_and_gives_the_seeds_workload(tmp_path):
    out = tmp_path / "r"
    write_report(out, seed_trials(), _score_only("weighted-step5-score"), PROV, mixed=False)
    text = (out / "report.md").read_text()
    assert "NASA-TLX form `weighted-step5-score`" in text
    st = _statistics(out)
    wwl = st[(st.test == "paired_t") & (st.outcome == "wwl")].iloc[0]
    assert wwl.family == "primary" and wwl.n == 4
    assert wwl.mean_diff == pytest.approx(38.275 - 52.675)
    # a score form has no subscales or raw TLX: no empty tables, tests or exclusions of them
    assert "TLX mental" not in text and "Raw TLX" not in text
    assert not (out / "data" / "tlx_mental.csv").exists()
    assert set(st.outcome) == {"completion_time_s", "success_rate", "wwl"}


def test_a_raw_tlx_form_makes_the_raw_tlx_the_primary_workload_outcome(tmp_path):
    tlx = seed_tlx()
    tlx["tlx_form"] = "raw-step5-scales"
    tlx = tlx.drop(columns=[c for c in tlx.columns if c.startswith("w_")] + ["wwl"])
    out = tmp_path / "r"
    write_report(out, seed_trials(), tlx, PROV, mixed=False)
    st = _statistics(out)
    primary = st[(st.test == "paired_t") & (st.family == "primary")]
    assert sorted(primary.outcome) == ["completion_time_s", "raw_tlx"]
    text = (out / "report.md").read_text()
    assert "NASA-TLX form `raw-step5-scales`" in text and "raw TLX" in text
    assert "the paired t-tests on completion time and raw TLX" in text
    assert (out / "figures" / "raw_tlx.png").exists()
