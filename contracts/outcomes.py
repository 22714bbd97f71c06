"""How a trial ended: ``success``, ``failed`` (timeout, unstable) or ``aborted`` (experimenter,
device, crash), always with a reason string. A failure is never recorded as a success."""
from __future__ import annotations

from dataclasses import dataclass

OUTCOMES = ("success", "failed", "aborted")

#: Reasons the harness itself produces, by outcome. Other reasons are allowed for ``aborted``
#: (an experimenter may type one), but ``success`` has exactly one.
KNOWN_REASONS = {
    "success": ("completed",),
    "failed": ("timeout", "unstable_physics", "tube_lost", "dropped", "rcm_violation"),
    "aborted": ("experimenter", "device", "crash", "interrupted"),
}


@dataclass(frozen=True)
class Outcome:
    """An outcome with its reason; validated on construction."""

    kind: str
    reason: str

    def __post_init__(self) -> None:
        if self.kind not in OUTCOMES:
            raise ValueError(f"outcome {self.kind!r} is not one of {', '.join(OUTCOMES)}")
        if not self.reason:
            raise ValueError("an outcome needs a reason string")
        if self.kind == "success" and self.reason != "completed":
            raise ValueError(f"a success has reason 'completed', not {self.reason!r}")
        if self.kind == "failed" and self.reason not in KNOWN_REASONS["failed"]:
            raise ValueError(
                f"failure reason {self.reason!r} is not one of {', '.join(KNOWN_REASONS['failed'])}"
            )

    @property
    def is_success(self) -> bool:
        return self.kind == "success"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "reason": self.reason}

    @classmethod
    def from_dict(cls, d: dict) -> "Outcome":
        return cls(d["kind"], d["reason"])


SUCCESS = Outcome("success", "completed")
