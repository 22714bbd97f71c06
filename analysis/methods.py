"""The report's methods paragraphs, which a paper can adapt, and the limits of synthetic data.

:func:`methods_paragraphs` says what was done: the protocol (blocks, counterbalancing, trials
per block), the NASA-TLX procedure with its references, the tests used and the software
versions. The protocol comes from the study's stored protocol where there is one, and is read
from the trials table otherwise (a study brought in with ``study import``). The NASA-TLX sentence
is :func:`nasa_tlx_sentence`, which takes the study's TLX form.

:func:`synthetic_caveats` states, where a report gives results, what synthetic participants
are: their trials come from the simulated operator, and their NASA-TLX forms from a response
model of each block's observables, so a workload difference between conditions in a synthetic
study is a consequence of that model, not a measurement of workload.
"""
from __future__ import annotations

import platform
from importlib import metadata
from typing import Mapping

import pandas as pd

from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec

from . import units
from .schema import PHASES
from .settings import AnalysisSettings

#: The distributions whose versions the methods name, in order, with the name a paper uses.
SOFTWARE: tuple[tuple[str, str], ...] = (
    ("numpy", "NumPy"), ("scipy", "SciPy"), ("statsmodels", "statsmodels"), ("pandas", "pandas"),
    ("matplotlib", "Matplotlib"), ("mujoco", "MuJoCo"), ("torch", "PyTorch"))

#: The works the methods cite, as the report's reference list prints them.
REFERENCES: tuple[str, ...] = (
    "Cohen, J. (1988). *Statistical Power Analysis for the Behavioral Sciences* (2nd ed.). "
    "Erlbaum.",
    "Hart, S. G., & Staveland, L. E. (1988). Development of NASA-TLX (Task Load Index): Results of "
    "empirical and theoretical research. In P. A. Hancock & N. Meshkati (Eds.), *Human Mental "
    "Workload* (pp. 139-183). North-Holland.",
    "Cousineau, D. (2005). Confidence intervals in within-subject designs: A simpler solution to "
    "Loftus and Masson's method. *Tutorials in Quantitative Methods for Psychology*, 1(1), 42-45.",
    "Holm, S. (1979). A simple sequentially rejective multiple test procedure. *Scandinavian "
    "Journal of Statistics*, 6(2), 65-70.",
    "Kerby, D. S. (2014). The simple difference formula: An approach to teaching nonparametric "
    "correlation. *Comprehensive Psychology*, 3, 11.IT.3.1.",
    "Kuznetsova, A., Brockhoff, P. B., & Christensen, R. H. B. (2017). lmerTest package: Tests "
    "in linear mixed effects models. *Journal of Statistical Software*, 82(13), 1-26.",
    "Lakens, D. (2013). Calculating and reporting effect sizes to facilitate cumulative science: "
    "a practical primer for t-tests and ANOVAs. *Frontiers in Psychology*, 4, 863.",
    "Morey, R. D. (2008). Confidence intervals from normalized data: A correction to Cousineau "
    "(2005). *Tutorials in Quantitative Methods for Psychology*, 4(2), 61-64.",
    "NASA Ames Research Center, Human Performance Research Group (1986). *NASA Task Load Index "
    "(TLX) v1.0: Paper and pencil package*.",
    "Seabold, S., & Perktold, J. (2010). Statsmodels: Econometric and statistical modeling with "
    "Python. *Proceedings of the 9th Python in Science Conference*.",
    "Satterthwaite, F. E. (1946). An approximate distribution of estimates of variance "
    "components. *Biometrics Bulletin*, 2(6), 110-114.",
    "Shapiro, S. S., & Wilk, M. B. (1965). An analysis of variance test for normality (complete "
    "samples). *Biometrika*, 52(3-4), 591-611.",
    "Student (1908). The probable error of a mean. *Biometrika*, 6(1), 1-25.",
    "Wilcoxon, F. (1945). Individual comparisons by ranking methods. *Biometrics Bulletin*, 1(6), "
    "80-83.",
)

#: What a synthetic participant's NASA-TLX form is (stated wherever workload results are).
SYNTHETIC_TLX_CAVEAT = (
    "The synthetic NASA-TLX responses are the output of a response model of the trial's "
    "observables (mostly its orientation corrections), so a {workload} difference between "
    "conditions in a synthetic study is a consequence of that model, not a measurement of "
    "workload.")


def as_tlx_form(form) -> TlxFormSpec:
    """A NASA-TLX form from what a caller has: a spec, a stored mapping, or None (the manual's
    form)."""
    if form is None:
        return DEFAULT_FORM
    if isinstance(form, TlxFormSpec):
        return form
    if isinstance(form, Mapping):
        return TlxFormSpec.from_mapping(form)
    raise TypeError(f"form must be a contracts.tlx_form.TlxFormSpec or a mapping, not "
                    f"{type(form).__name__}")


def nasa_tlx_sentence(form: TlxFormSpec | Mapping | None = None) -> str:
    """The methods' NASA-TLX procedure, for the study's form.

    Parameters
    ----------
    form : TlxFormSpec or mapping, optional
        The study's NASA-TLX form (:class:`contracts.tlx_form.TlxFormSpec`, or a stored
        protocol's ``tlx`` mapping). Default: the paper-and-pencil manual's weighted form,
        ratings 0-100 in steps of 5, 15 pairwise comparisons.

    Returns
    -------
    str
        The procedure in a few sentences, citing Hart & Staveland (1988) and the NASA TLX
        manual (1986).
    """
    spec = as_tlx_form(form)
    text = spec.description().sentence
    if spec.has_picks:
        text += (" The 15 pairs of subscales were shown in a random order with random sides, "
                 "and a subscale's weight is the number of pairs in which it was chosen (0-5).")
    if spec.per_scale:
        text += (" Performance runs from Good (0) to Poor (100), the other subscales from Low to "
                 "High.")
    return text + (" The procedure follows the NASA TLX paper-and-pencil manual (NASA Ames "
                   "Research Center, 1986) and Hart & Staveland (1988).")


def _and(items: list[str]) -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def _trials(n: int) -> str:
    return f"{n} trial{'s' if n != 1 else ''}"


def _phase_text(phase: str, blocks: list[Mapping]) -> str:
    """``4 test blocks of 3 trials, one per condition (a, b, c and d)`` for a phase's blocks."""
    conds = [str(b["condition"]) for b in blocks]
    counts = {int(b["trials"]) for b in blocks}
    if len(counts) == 1 and len(set(conds)) == len(conds):
        k = counts.pop()
        if len(blocks) == 1:
            return f"a {phase} block of {_trials(k)}, {conds[0]}"
        return f"{len(blocks)} {phase} blocks of {_trials(k)}, one per condition ({_and(conds)})"
    return f"{len(blocks)} {phase} blocks (" + "; ".join(
        f"{c}, {_trials(int(b['trials']))}" for c, b in zip(conds, blocks)) + ")"


def protocol_sentences(trials: pd.DataFrame, protocol: Mapping | None = None) -> str:
    """The protocol in words: blocks, trials per block, counterbalancing, NASA-TLX forms.

    Parameters
    ----------
    trials : DataFrame
        The tidy trials table (read when ``protocol`` is None).
    protocol : mapping, optional
        The study's protocol as stored with its sessions (``name``, ``blocks`` with ``phase``,
        ``condition``, ``trials``, ``tlx``; ``counterbalance``, ``same_trials_across_conditions``,
        ``trial_seeds``).

    Returns
    -------
    str
    """
    orders = units.condition_order(trials)
    n = int(trials["participant"].nunique())
    observed = "; ".join(f"{o.replace('>', ', ')} ({k})" for o, k in orders.value_counts().items())
    if protocol and protocol.get("blocks"):
        blocks = [dict(b) for b in protocol["blocks"]]
        name = protocol.get("name")
        head = (f"Each participant did one session of the protocol `{name}` ({len(blocks)} blocks, "
                "in the order of the first participant): " if name else
                f"Each participant did one session of {len(blocks)} blocks (in the order of the "
                "first participant): ")
        phases = [p for p in PHASES if any(b["phase"] == p for b in blocks)]
        text = head + ", then ".join(_phase_text(p, [b for b in blocks if b["phase"] == p])
                                     for p in phases) + "."
        test_conditions = list(dict.fromkeys(b["condition"] for b in blocks
                                             if b["phase"] == "test"))
        scheme = protocol.get("counterbalance", "latin_square")
        if scheme == "latin_square" and len(test_conditions) > 1:
            square = "AB/BA" if len(test_conditions) == 2 else "a balanced Latin square"
            text += (f" The order of the conditions within each phase was counterbalanced across "
                     f"participants by participant index ({square}).")
        elif scheme == "none":
            text += " Every participant did the blocks in the order written (no counterbalancing)."
        if protocol.get("same_trials_across_conditions", False):
            seeds = ("and operator noise seeds" if protocol.get("trial_seeds", "shared") == "shared"
                     else "(each block with its own operator noise seeds)")
            text += (f" Within a phase every condition had the same peg pairs {seeds}, in a "
                     "shuffled order.")
        tlx_after = [b for b in blocks if b.get("tlx")]
        if tlx_after:
            where = ("each test block" if all(b["phase"] == "test" for b in tlx_after)
                     and len(tlx_after) == sum(b["phase"] == "test" for b in blocks)
                     else f"{len(tlx_after)} of the blocks")
            text += f" A NASA-TLX form followed {where}."
    else:
        per_block = trials.groupby(["participant", "block", "phase", "condition"],
                                   sort=False)["trial"].nunique()
        per_block = per_block.reset_index()
        parts = []
        for p in PHASES:
            d = per_block[per_block["phase"] == p]
            if len(d):
                conds = units.ordered_conditions(d["condition"])
                k = int(d["trial"].mode().iloc[0])
                parts.append(f"{p} trials of {_and(conds)} (typically {_trials(k)} per block)")
        text = ("The study's protocol is not on record (as for records brought in with study "
                "import); its trials table holds " + "; ".join(parts) + ".")
    if n:
        text += f" Observed condition orders over the {n} participants: {observed}."
    return text


def _level(settings: AnalysisSettings) -> str:
    return ("participant x condition cells" if settings.mixed_random == "participant_condition"
            else "trials")


def _fits_sentences(settings: AnalysisSettings, mixed_rows: pd.DataFrame | None) -> list[str]:
    """What the fits did, from the statistics table's columns (``mean_diff``, ``p``,
    ``df_method``, ``df_fallback_reason``): models that could not be fitted, tests without
    degrees of freedom left, Satterthwaite's df that could not be computed."""
    if mixed_rows is None or not len(mixed_rows):
        return []
    m = len(mixed_rows)

    def of(k):
        return ("the comparison" if m == 1 else
                f"{'every one' if k == m else k} of the {m} comparisons")

    fitted = mixed_rows["mean_diff"].notna()
    tested = mixed_rows["p"].notna()
    method = mixed_rows["df_method"].astype(str)
    out = []
    if (~fitted).any():
        k = int((~fitted).sum())
        out.append(f"In this study the model could not be fitted for {of(k)} (too few participants "
                   "or conditions, or fixed effects the trials cannot estimate; the reasons are in "
                   "the statistics notes).")
    for which, words in (("containment",
                          f"the {_level(settings)} left no degrees of freedom for a t"),
                         ("satterthwaite", "Satterthwaite's degrees of freedom were below 1")):
        untested = fitted & ~tested & (method == which)
        if untested.any():
            k = int(untested.sum())
            out.append(f"For {of(k)} {words}, so the model's estimate is given without "
                       "a test or CI.")
    if settings.mixed_inference == "satterthwaite_t":
        fell = (fitted & (method == "containment")
                & (mixed_rows["df_fallback_reason"].astype(str) != ""))
        if fell.any():
            k = int(fell.sum())
            out.append(f"Satterthwaite's degrees of freedom could not be computed for {of(k)} (a "
                       "variance estimated at 0, or a likelihood not curved in every variance: "
                       "df_fallback_reason in data/statistics.csv), which used the degrees of "
                       f"freedom of the {_level(settings)} instead.")
    return out


def tests_sentences(conditions: list[str], settings: AnalysisSettings | None = None, *,
                    mixed_rows: pd.DataFrame | None = None) -> str:
    """The analysis: unit of analysis, the tests, the Holm families.

    Parameters
    ----------
    conditions : list of str
        The conditions analysed.
    settings : AnalysisSettings, optional
        What the analysis ran with (default: its defaults): the phase, whether and how the mixed
        model was fitted and tested, the TLX form, the confidence, the declared exclusions.
    mixed_rows : DataFrame, optional
        The mixed model's rows of the statistics table: what its fits did (not fitted, no
        degrees of freedom left, Satterthwaite's df not computable) is said from their columns.

    Returns
    -------
    str
    """
    settings = settings or AnalysisSettings()
    reference, primary = settings.reference, settings.primary_comparison
    conf = settings.confidence_pct
    trials = "successful test trials" if settings.phase == "test" else (
        "successful trials, familiarisation included" if settings.phase is None
        else f"successful {settings.phase} trials")
    others = [c for c in conditions if c != reference]
    text = (f"Trials were reduced to one value per participant and condition (the mean of the "
            f"{trials}; success rate, drops and regrasps over successful and failed "
            "trials; aborted trials left out), and "
            + (f"{_and(others)} {'was' if len(others) == 1 else 'were each'} compared with "
               f"{reference}" if others else "no comparison was possible")
            + f", as condition minus reference. Per measure: a paired t-test with the mean "
            f"difference, its {conf} CI and d_z = mean / SD of the differences (Student, 1908; "
            "Cohen, 1988; Lakens, 2013); an exact Wilcoxon signed-rank test with the "
            "matched-pairs rank-biserial correlation (Wilcoxon, 1945; Kerby, 2014); and a "
            "Shapiro-Wilk test of the differences (Shapiro & Wilk, 1965).")
    if settings.exclusions:
        k = len(settings.exclusions)
        text += (" One declared exclusion (listed with its reason in the exclusions table) was "
                 "removed before the analysis." if k == 1 else
                 f" {k} declared exclusions (listed with their reasons in the exclusions table) "
                 "were removed before the analysis.")
    if settings.mixed:
        cell = settings.mixed_random == "participant_condition"
        level = _level(settings)
        text += (f" As a sensitivity analysis, a linear mixed model of the trial-level completion "
                 f"times of the {trials} of each condition and the reference, with "
                 "condition, practice (the trial's position in the session) and condition order "
                 "as fixed effects and "
                 + ("random intercepts per participant and per participant x condition (so that "
                    "the condition's effect may differ between participants)" if cell else
                    "a random intercept per participant")
                 + ", was fitted by REML (the harness's own fit, which gives the estimates of "
                 "statsmodels MixedLM; Seabold & Perktold, 2010); "
                 + (f"its condition effect was tested with t on the degrees of freedom of the "
                    f"{level} (their number - participants - within-participant fixed effects), "
                    f"with {conf} CIs from that t."
                    if settings.mixed_inference == "containment_t" else
                    "its condition effect was tested with t on Satterthwaite's degrees of freedom "
                    "(Satterthwaite, 1946; as lmerTest computes them, Kuznetsova et al., 2017), "
                    f"with {conf} CIs from that t; where those cannot be computed, on the degrees "
                    f"of freedom of the {level} (their number - participants - within-participant "
                    "fixed effects)." if settings.mixed_inference == "satterthwaite_t" else
                    f"its condition effect was tested with Wald z, with Wald {conf} CIs."))
        fits = _fits_sentences(settings, mixed_rows)
        if fits:
            text += " " + " ".join(fits)
    workload = "WWL" if settings.workload == "wwl" else "raw TLX"
    text += (" All p values are two-sided; Holm's correction (Holm, 1979) was applied within "
             "each family of tests: primary ("
             + (f"the t-tests on completion time and {workload}, {primary} vs {reference}"
                if primary in conditions else
                f"empty: the study has no {primary} condition, so these t-tests are in the "
                "secondary family")
             + "), secondary (the other t-tests), nonparametric, assumption and sensitivity.")
    return text


def software_versions() -> dict[str, str]:
    """The versions of Python and of :data:`SOFTWARE` here (``not installed`` where absent).

    Returns
    -------
    dict
        Paper name -> version, Python first.
    """
    out = {"Python": platform.python_version()}
    for dist, name in SOFTWARE:
        try:
            out[name] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def software_sentence(versions: Mapping[str, str] | None = None,
                      code_version: str | None = None) -> str:
    """The software in one sentence.

    Parameters
    ----------
    versions : mapping, optional
        Name -> version (default: :func:`software_versions`).
    code_version : str, optional
        The harness's version the trials were recorded with.

    Returns
    -------
    str
    """
    versions = software_versions() if versions is None else versions
    listed = _and([f"{k} {v}" for k, v in versions.items()])
    text = (f"The analysis ran with {listed} (the apparatus simulates with MuJoCo; the online "
            "segmenter runs on PyTorch).")
    if code_version:
        text += f" The trials were recorded with the harness at code version {code_version}."
    return text


def methods_paragraphs(trials: pd.DataFrame, *, conditions: list[str],
                       settings: AnalysisSettings | None = None, protocol: Mapping | None = None,
                       has_tlx: bool = True, statistics: pd.DataFrame | None = None,
                       code_version: str | None = None,
                       versions: Mapping[str, str] | None = None) -> list[str]:
    """The report's methods section.

    Parameters
    ----------
    trials : DataFrame
        The tidy trials table.
    conditions : list of str
        The conditions analysed.
    settings : AnalysisSettings, optional
        What the analysis ran with (``Analysis.settings``; default its defaults): its TLX form
        is the one the NASA-TLX sentence describes, its mixed-model settings the ones the tests
        sentence states.
    protocol : mapping, optional
        The study's stored protocol (see :func:`protocol_sentences`).
    has_tlx : bool
        Whether the study holds NASA-TLX forms.
    statistics : DataFrame, optional
        The statistics table; its mixed-model rows say what the fits did (see
        :func:`tests_sentences`).
    code_version : str, optional
        The harness's version the trials were recorded with.
    versions : mapping, optional
        Software versions (default: :func:`software_versions`).

    Returns
    -------
    list of str
        Paragraphs: protocol, NASA-TLX (when there are forms), tests, software.
    """
    settings = settings or AnalysisSettings()
    out = [protocol_sentences(trials, protocol)]
    if has_tlx:
        out.append(nasa_tlx_sentence(settings.tlx_form))
    mixed_rows = None if statistics is None else statistics[statistics["test"] == "mixedlm"]
    out.append(tests_sentences(conditions, settings, mixed_rows=mixed_rows))
    out.append(software_sentence(versions, code_version))
    return out


def _flag(s: pd.Series) -> pd.Series:
    return s.map(lambda v: str(v).strip().lower() in ("true", "1", "yes"))


def synthetic_caveats(trials: pd.DataFrame, tlx: pd.DataFrame | None,
                      tlx_form: TlxFormSpec | Mapping | None = None) -> list[str]:
    """What a reader must know about synthetic participants, where results are given.

    Parameters
    ----------
    trials : DataFrame
        The tidy trials table (``synthetic`` per row).
    tlx : DataFrame or None
        The tidy TLX table (``synthetic``, and ``model_output`` where the store has it).
    tlx_form : TlxFormSpec or mapping, optional
        The study's NASA-TLX form (names the workload measure).

    Returns
    -------
    list of str
        Empty when every participant is a person.
    """
    out = []
    per = (_flag(trials["synthetic"]).groupby(trials["participant"]).all() if len(trials)
           else pd.Series(dtype=bool))
    n_syn, n = int(per.sum()), int(len(per))
    if n_syn:
        who = "Every participant is" if n_syn == n else f"{n_syn} of the {n} participants are"
        out.append(f"{who} synthetic: their trials are runs of the simulated operator, "
                   "not of people.")
    if tlx is not None and len(tlx):
        col = "model_output" if "model_output" in tlx.columns else "synthetic"
        k = int(_flag(tlx[col]).sum())
        if k:
            workload = as_tlx_form(tlx_form).workload_name.split(" (")[-1].rstrip(")")
            lead = "" if k == len(tlx) else f"{k} of the {len(tlx)} NASA-TLX forms are synthetic. "
            out.append(lead + SYNTHETIC_TLX_CAVEAT.format(workload=workload))
    return out
