"""The study's conditions and phases, in the order tables and figures show them."""
from __future__ import annotations

#: Conditions a block can have. ``unassisted`` is the reference of every comparison; ``assisted``
#: is driven by the study's segmenter; the others are validity checks driven by the simulator's
#: ground truth (the largest possible effect, a placebo shown active but never acting, the
#: assistance aimed at the wrong segment).
CONDITIONS: tuple[str, ...] = ("unassisted", "assisted", "assisted_oracle", "placebo",
                               "wrong_target")
#: The reference condition.
REFERENCE = "unassisted"
#: The comparison condition of the primary family of tests.
PRIMARY_COMPARISON = "assisted"
#: Phases of a session: practice first, then the trials that are analysed.
PHASES: tuple[str, ...] = ("familiarisation", "test")
