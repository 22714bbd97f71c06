"""The validity protocol end to end, with the real simulator and a synthetic participant: the
placebo's assistance never acts, so a placebo trial is exactly the unassisted trial of the same
pegs, seed and place in the session (its trials differ from the unassisted block's only by their
place: learning); the oracle-driven assistance, which really turns the tool, makes the same trials
faster."""
import io

import numpy as np
import pytest

from study.config import compose, to_object
from study.session.runner import default_player, run_participant
from study.session.trials import trial_to_play
from study.sim.measures import orientation_corrections
from study.storage import StudyStore

ONE_EACH = ("protocol.blocks=[{phase:test,condition:unassisted,trials:1,tlx:false},"
            "{phase:test,condition:placebo,trials:1,tlx:false},"
            "{phase:test,condition:assisted_oracle,trials:1,tlx:false}]")


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    root = tmp_path_factory.mktemp("validity")
    cfg = to_object(compose("run", ["study=v", "participant=P01", "protocol=validity",
                                    ONE_EACH, f"storage.root={root}",
                                    "apparatus.frames.enabled=false"]), "run")
    run_participant(cfg, out=io.StringIO())
    with StudyStore.open(root, "v", create=False) as store:
        table = store.trials_table()
        participant = store.get_participant("P01")
    return cfg, participant, table


def _by_pair(trials, condition):
    d = trials[trials.condition == condition]
    return {(r.peg_from, r.peg_to, r.seed): r for r in d.itertuples()}


def test_placebo_is_the_unassisted_trial_exactly(trials):
    cfg, participant, trials = trials
    assert set(trials.outcome) == {"success"}
    unassisted, placebo = _by_pair(trials, "unassisted"), _by_pair(trials, "placebo")
    assert unassisted.keys() == placebo.keys() and len(placebo) == 1   # the same trial
    assert all(p.assist_fraction == 0.0 for p in placebo.values())
    # the first placebo trial played again unassisted, at its own place in the session
    p = min(placebo.values(), key=lambda r: r.seq)
    start = _Start(p)
    player = default_player(cfg, participant, io.StringIO())
    try:
        again, _ = player.play(trial_to_play(start, "P01", cfg.assistance, None))
    finally:
        player.close()
    assert again.condition == "unassisted" and again.assistance["mode"] == "none"
    assert again.completion_time_s == p.completion_time_s
    assert orientation_corrections(again) == p.orientation_corrections   # from the recording


class _Start:
    """A stored placebo trial as the store starts it, with the unassisted condition."""

    def __init__(self, row):
        self.session_number, self.block, self.trial, self.attempt = 1, row.block, row.trial, 9
        self.peg_from, self.peg_to, self.seed = row.peg_from, row.peg_to, row.seed
        self.condition, self.seq, self.n_trials, self.phase = "unassisted", row.seq, 3, row.phase
        self.trial_id = f"P01-s1-b{row.block}-t{row.trial}-a9"


def test_the_oracle_assistance_turns_the_tool_and_shortens_the_same_trials(trials):
    _, _, trials = trials
    unassisted, oracle = _by_pair(trials, "unassisted"), _by_pair(trials, "assisted_oracle")
    assert unassisted.keys() == oracle.keys()
    assert all(o.assist_fraction > 0 for o in oracle.values())
    keys = sorted(unassisted)
    u = np.array([unassisted[k].completion_time_s for k in keys])
    o = np.array([oracle[k].completion_time_s for k in keys])
    assert o.mean() < u.mean()
    assert (np.array([oracle[k].orientation_corrections for k in keys])
            <= np.array([unassisted[k].orientation_corrections for k in keys])).all()
