"""The label vocabulary of the seed task: 9 segments, 8 transitions, stable integer ids.

The vocabulary is written into every trial file's manifest (see :mod:`study.trialfile`), so the
segmenter and the analysis read it from the data and never import :mod:`study`. The ids are part
of the file format: never renumber them; a new vocabulary gets a new ``VOCABULARY_VERSION``.

A drop (the tube off every peg and out of the jaws) sends the label back to the reach segment of
the current half of the task (``REACH_FOR``), unless the apparatus is configured to fail the trial.
"""
from __future__ import annotations

VOCABULARY_VERSION = 1

#: Segment names in task order; the index is the segment id.
SEGMENTS: tuple[str, ...] = (
    "reach_left",       # 0: from the centre of the view to the tube on the left peg
    "grasp_left",       # 1: close the jaws on the tube and lift it 30 mm
    "transport_right",  # 2: carry the tube to the right peg
    "place_right",      # 3: lower it onto the right peg and open the jaws
    "return_centre",    # 4: bring the empty tool back to the centre of the view
    "reach_right",      # 5: to the tube on the right peg
    "grasp_right",      # 6: close the jaws on it and lift it 30 mm
    "transport_left",   # 7: carry it back to the original left peg
    "place_left",       # 8: lower it onto the left peg and open the jaws (task complete)
)
SEGMENT_ID: dict[str, int] = {name: i for i, name in enumerate(SEGMENTS)}
N_SEGMENTS = len(SEGMENTS)

#: Transition k is the boundary from segment k to segment k + 1.
TRANSITIONS: tuple[str, ...] = tuple(f"{a}->{b}" for a, b in zip(SEGMENTS[:-1], SEGMENTS[1:]))

#: After a drop in segment s, the label returns to REACH_FOR[s].
REACH_FOR: dict[int, int] = {s: (0 if s < 5 else 5) for s in range(N_SEGMENTS)}

#: Segments in which the tube should be in the jaws or being seated; a drop is only possible here.
CARRY_SEGMENTS = frozenset({1, 2, 3, 6, 7, 8})

#: Segments the assistance targets: reaching and grasping (grasp orientation), placing (release).
GRASP_SEGMENTS = frozenset({0, 1, 5, 6})
PLACE_SEGMENTS = frozenset({3, 8})


def vocabulary() -> dict:
    """The vocabulary as plain data, the form stored in a trial file manifest."""
    return {
        "version": VOCABULARY_VERSION,
        "segments": list(SEGMENTS),
        "transitions": list(TRANSITIONS),
        "drop_returns_to": {str(k): v for k, v in REACH_FOR.items()},
    }
