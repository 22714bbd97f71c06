"""What the report says: "Results in brief" names the comparison of every sentence (per
comparison under the validity protocol), the methods paragraph (protocol, NASA-TLX procedure with
its references, tests, software versions), and the limits of synthetic participants stated where
the results are."""
from __future__ import annotations

from importlib import metadata

import pytest

from analysis import methods
from analysis.report import write_report
from analysis_testdata import seed_tlx, seed_trials
from contracts.tlx_form import TlxFormSpec
from report_testdata import validity_report, validity_study

COMPARISONS = ("assisted_oracle vs unassisted", "placebo vs unassisted",
               "wrong_target vs unassisted")


def _section(md: str, heading: str) -> str:
    start = md.index(f"## {heading}\n")
    nxt = md.find("\n## ", start + 1)
    return md[start: nxt if nxt > 0 else None]


def _bullets(text: str) -> list[str]:
    return [line[2:] for line in text.splitlines() if line.startswith("- ")]


@pytest.fixture(scope="module")
def validity_md(tmp_path_factory):
    return (validity_report(tmp_path_factory) / "report.md").read_text()


@pytest.fixture(scope="module")
def people_md(tmp_path_factory):
    """The seed's four people (two conditions), without the mixed model."""
    out = tmp_path_factory.mktemp("people") / "r"
    return write_report(out, seed_trials(), seed_tlx(), {}, mixed=False).read_text()


def test_every_sentence_of_the_brief_names_its_comparison(validity_md):
    items = _bullets(_section(validity_md, "Results in brief"))
    tests = [i for i in items if not i.startswith("Sensitivity")]
    assert len(tests) == 3 * 5 and len(set(tests)) == len(tests)
    for comp in COMPARISONS:
        mine = [i for i in tests if i.startswith(comp + ", ")]
        assert len(mine) == 5, comp
        mixed = [i for i in mine if "linear mixed model" in i]
        assert len(mixed) == 1 and f"{comp.split(' vs ')[0]} vs unassisted b = " in mixed[0]
        assert sum("t(3) = " in i for i in mine) == 2 and sum("Wilcoxon" in i for i in mine) == 2
    assert all(any(i.startswith(c) for c in COMPARISONS) for i in tests)
    assert ("no assisted condition, so its primary family is empty"
            in _section(validity_md, "Results in brief"))


def test_a_study_of_two_conditions_names_its_comparison_too(people_md):
    tests = [i for i in _bullets(_section(people_md, "Results in brief"))
             if not i.startswith("Sensitivity")]
    assert len(tests) == 4 and all(i.startswith("assisted vs unassisted, ") for i in tests)


def test_the_methods_give_protocol_tlx_tests_and_software(validity_md):
    m = _section(validity_md, "Methods")
    assert "the protocol `validity` (5 blocks, in the order of the first participant)" in m
    assert "a familiarisation block of 2 trials, unassisted, then 4 test blocks of 3 trials, one " \
           "per condition (unassisted, placebo, wrong_target and assisted_oracle)" in m
    assert "counterbalanced across participants by participant index (a balanced Latin square)" in m
    assert "A NASA-TLX form followed each test block." in m
    assert "Hart & Staveland (1988)" in m and "NASA Ames Research Center, 1986" in m
    for test in ("paired t-test", "Wilcoxon signed-rank", "Shapiro-Wilk", "linear mixed model",
                 "Holm's correction"):
        assert test in m, test
    for dist, name in (("numpy", "NumPy"), ("scipy", "SciPy"), ("statsmodels", "statsmodels"),
                       ("mujoco", "MuJoCo"), ("torch", "PyTorch")):
        assert f"{name} {metadata.version(dist)}" in m, name
    assert "Python 3." in m and "code version 0123abc" in m
    refs = _section(validity_md, "References")
    assert "Hart, S. G., & Staveland, L. E. (1988)" in refs and "(TLX) v1.0" in refs


def test_without_a_stored_protocol_the_design_is_read_from_the_trials():
    t, _ = validity_study(4)
    text = methods.protocol_sentences(t)
    assert ("not on record" in text
            and "familiarisation trials of unassisted (typically 2 trials per block)" in text)
    assert ("test trials of unassisted, assisted_oracle, placebo and wrong_target "
            "(typically 3 trials" in text)


def test_the_nasa_tlx_sentence_takes_the_studys_form():
    default = methods.nasa_tlx_sentence()
    assert "rated 0-100 in steps of 5" in default and "15 pairwise comparisons" in default
    assert "Hart & Staveland (1988)" in default and "(NASA Ames Research Center, 1986)" in default
    raw = methods.nasa_tlx_sentence(TlxFormSpec(resolution="step1", weighting="raw"))
    assert "raw NASA-TLX" in raw and "steps of 1" in raw and "15 pairs" not in raw
    assert methods.nasa_tlx_sentence({"weighting": "weighted", "record": "score"}) != default
    with pytest.raises(TypeError, match="TlxFormSpec or a mapping"):
        methods.nasa_tlx_sentence("weighted")


def test_the_limits_of_synthetic_participants_stand_where_the_results_are(validity_md, people_md):
    caveat = methods.SYNTHETIC_TLX_CAVEAT.format(workload="WWL")
    assert caveat.startswith("The synthetic NASA-TLX responses are the output of a response model "
                             "of the trial's observables (mostly its orientation corrections)")
    for section in ("Results in brief", "Workload (NASA-TLX)", "Statistics"):
        assert caveat in _section(validity_md, section), section
    assert "Every participant is synthetic" in _section(validity_md, "Results in brief")
    assert "synthetic" not in people_md
    assert methods.synthetic_caveats(seed_trials(), seed_tlx()) == []
