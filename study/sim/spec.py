"""What a trial is asked to be (:class:`TrialSpec`) and how an operator stops one early
(:class:`AbortTrial`)."""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class TrialSpec:
    """What distinguishes one trial: its id, pegs, seed, condition and place in the session."""

    trial_id: str
    origin: int            # left peg index
    target: int            # right peg index
    seed: int              # the operator's noise seed
    condition: str = "unassisted"
    trial_index: int = 0   # how many trials this operator has done before (learning)
    extra: dict = field(default_factory=dict)


class AbortTrial(Exception):
    """Raised by an operator (a person's device, the experimenter) to abort the trial.

    Parameters
    ----------
    reason : str
        The abort's reason as the outcome records it (default ``experimenter``).
    """

    def __init__(self, reason: str = "experimenter") -> None:
        super().__init__(reason)
        self.reason = reason
