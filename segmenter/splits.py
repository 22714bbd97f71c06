"""Train/test splits by demonstration that cover the recording conditions.

Splits are by demonstration, never by frame: the seed's protocol holds ``n_test`` demonstrations
out at random (:func:`split_demonstrations`), and leave-demonstrations-out cross-validation puts
every demonstration in exactly one test fold (:func:`cv_folds`).

Why coverage: a random split of 14 demonstrations can leave a recording condition out of the
training part altogether. On the apparatus recordings this happened twice, and each time it, not
the method, decided the fold: every demonstration whose tube started on the middle left peg was
held out together (each method then read that start as transport: 0.63-0.72 accuracy against
0.9 in the other folds), and all three demonstrations with a drop fell in one test fold, where
even the supervised classifier scored 0.72. Such a fold measures extrapolation to a condition
never shown, which is not what the seed's protocol asks. So, as stratified cross-validation does
for classes, a split here must *cover*: every value of every ``stratify_by`` condition in a test
part also occurs in its training part.

Conditions are facts of how each demonstration was recorded (``Demonstration.conditions``, e.g.
the trial's origin and target peg and whether it had a drop), never its frames or labels, so no
test label reaches anything that is fit. The search is deterministic: draws are taken one after
another from a generator seeded with ``seed`` and the first covering draw is used; the first draw
is the plain random split, so a split that already covers is unchanged. A value held by only one
demonstration can never be on both sides of a split, so it is exempt from the
requirement; if no draw within ``MAX_DRAWS`` covers, the draw that leaves the fewest values
uncovered is used and :class:`UncoveredSplitWarning` names them.
"""
from __future__ import annotations

import warnings
from collections import Counter
from typing import Hashable, Optional, Sequence

import numpy as np

from segmenter.data import Demonstration
from segmenter.errors import DataError

#: Draws tried before giving up on a covering split (each draw costs microseconds).
MAX_DRAWS = 2000


class UncoveredSplitWarning(UserWarning):
    """No split within the draws covers every condition; the message names what is uncovered."""


def conditions_of(demos: Sequence[Demonstration], stratify_by: Sequence[str]
                  ) -> Optional[list[tuple[Hashable, ...]]]:
    """Per demonstration, the values of the ``stratify_by`` conditions (None: nothing to cover).

    Demonstrations that carry no conditions at all (synthetic data, arrays handed in directly)
    are split at random; a condition missing from some that do carry conditions is an error."""
    keys = list(stratify_by)
    if not keys or not any(d.conditions for d in demos):
        return None
    for d in demos:
        missing = [k for k in keys if k not in d.conditions]
        if missing:
            have = ", ".join(sorted(d.conditions)) or "none"
            raise DataError(f"evaluation.stratify_by names {missing[0]!r}, which demonstration "
                            f"{d.name!r} does not record; its conditions: {have}")
    return [tuple(d.conditions[k] for k in keys) for d in demos]


def _uncovered(train: np.ndarray, test: np.ndarray, conds: Sequence[tuple],
               keys: Sequence[str], coverable: set) -> list[str]:
    out = []
    for j, key in enumerate(keys):
        seen = {conds[i][j] for i in train}
        for v in sorted({conds[i][j] for i in test} - seen, key=repr):
            if (j, v) in coverable:
                out.append(f"{key}={v!r}")
    return out


def _coverable(conds: Sequence[tuple], n_keys: int) -> set:
    counts = Counter((j, c[j]) for c in conds for j in range(n_keys))
    return {jv for jv, n in counts.items() if n >= 2}


def _search(draw, n_demos: int, conds, keys, what: str):
    """The first draw whose every (train, test) pair covers, else the least uncovered one."""
    if conds is None:
        return draw()
    coverable = _coverable(conds, len(keys))
    best, best_missing = None, None
    for _ in range(MAX_DRAWS):
        pairs = draw()
        missing = sorted({m for tr, te in pairs for m in _uncovered(tr, te, conds, keys,
                                                                    coverable)})
        if not missing:
            return pairs
        if best_missing is None or len(missing) < len(best_missing):
            best, best_missing = pairs, missing
    warnings.warn(f"no {what} of {n_demos} demonstrations within {MAX_DRAWS} draws has "
                  f"{', '.join(best_missing)} in every training part; using the one that leaves "
                  f"the fewest conditions uncovered", UncoveredSplitWarning, stacklevel=3)
    return best


def split_demonstrations(demos: Sequence[Demonstration], n_test: int = 5, min_train: int = 2,
                         seed: int = 0, stratify_by: Sequence[str] = ()
                         ) -> tuple[list[Demonstration], list[Demonstration]]:
    """The seed's split: ``n_test`` demonstrations held out at random (seeded), the rest train;
    the first draw (seeded) whose training part covers ``stratify_by`` (see the module doc)."""
    need = n_test + min_train
    if len(demos) < need:
        raise DataError(f"the split needs at least {need} demonstrations ({n_test} held out for "
                        f"testing + {min_train} for training); got {len(demos)}")
    rng = np.random.default_rng(seed)
    n = len(demos)

    def draw():
        test = np.sort(rng.choice(n, size=n_test, replace=False))
        return [(np.setdiff1d(np.arange(n), test), test)]

    conds = conditions_of(demos, stratify_by)
    [(train_idx, test_idx)] = _search(draw, n, conds, list(stratify_by), "split")
    test_set = set(test_idx.tolist())
    return ([d for i, d in enumerate(demos) if i not in test_set],
            [d for i, d in enumerate(demos) if i in test_set])


def cv_folds(n_demos: int, n_folds: int, seed: int = 0, min_train: int = 2,
             conditions: Optional[Sequence[tuple]] = None, stratify_by: Sequence[str] = ()
             ) -> list[tuple[np.ndarray, np.ndarray]]:
    """Leave-demonstrations-out folds: (train indices, test indices), every demo tested once.

    ``conditions`` (from :func:`conditions_of`, one tuple per demonstration, in the order of
    ``stratify_by``): the folds are the first seeded draw whose every training part covers them.
    """
    if n_folds < 2 or n_demos < n_folds or n_demos - int(np.ceil(n_demos / n_folds)) < min_train:
        raise DataError(f"{n_folds}-fold cross-validation needs at least "
                        f"{max(n_folds, min_train + 1)} demonstrations with {min_train} or more "
                        f"left for training in every fold; got {n_demos}")
    if conditions is not None and len(conditions) != n_demos:
        raise ValueError(f"{len(conditions)} condition tuples for {n_demos} demonstrations")
    rng = np.random.default_rng(seed)

    def draw():
        folds = np.array_split(rng.permutation(n_demos), n_folds)
        return [(np.sort(np.concatenate([f for j, f in enumerate(folds) if j != i])),
                 np.sort(folds[i])) for i in range(n_folds)]

    keys = list(stratify_by) or [f"condition {j}" for j in range(len((conditions or [()])[0]))]
    return _search(draw, n_demos, conditions, keys, f"{n_folds}-fold partition")


def demo_folds(demos: Sequence[Demonstration], n_folds: int, seed: int = 0, min_train: int = 2,
               stratify_by: Sequence[str] = ()) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`cv_folds` of ``demos``, covering their ``stratify_by`` conditions."""
    return cv_folds(len(demos), n_folds, seed, min_train, conditions_of(demos, stratify_by),
                    stratify_by)


def configured_split(demos: Sequence[Demonstration], ev) -> tuple[list[Demonstration],
                                                                  list[Demonstration]]:
    """The single split of an :class:`segmenter.config.EvaluationConfig` ``ev``."""
    return split_demonstrations(demos, ev.n_test, ev.min_train, ev.split_seed, ev.stratify_by)


def configured_folds(demos: Sequence[Demonstration], ev, n_folds: Optional[int] = None
                     ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The cross-validation folds of ``ev`` (``n_folds`` instead of ``ev.cv_folds`` if given)."""
    return demo_folds(demos, n_folds or ev.cv_folds, ev.split_seed, ev.min_train,
                      ev.stratify_by)
