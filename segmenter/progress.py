"""Progress callbacks of the long loops: ``progress(stage, k, n)``, k of n steps of a stage done.

Every fitting and evaluation entry point (:meth:`segmenter.model.Segmenter.fit`,
:func:`segmenter.evaluate.evaluate`, :func:`segmenter.evaluate.latency_table`, and the feature
pipeline, autoencoder and mixtures under them) takes an optional ``progress`` callable. A loop
calls it with ``k = 0`` when it starts and with the number of steps done after each step, the
last call with ``k = n``. The default ``None`` is silent. A callback only observes: it is never
given a random generator or a tensor, so a fit is the same computation, bit for bit, with or
without one. Callbacks are never stored on a fitted object (models are pickled).

The stage names are the constants below; a caller (``study``'s progress reporter) shows them as
they are, e.g. ``backbone epoch 3/8``.
"""
from __future__ import annotations

from typing import Callable, Optional

#: ``progress(stage, k, n)``: k of the stage's n steps are done.
ProgressCallback = Callable[[str, int, int], None]

BACKBONE_EPOCHS = "backbone epoch"
BATCHNORM_FRAMES = "batch-norm frames"
FEATURE_FRAMES = "feature frames"
AUTOENCODER_EPOCHS = "autoencoder epoch"
AUTOENCODER_TRIALS = "autoencoder tuning trial"
VISUAL_K = "visual k candidate"
FLAT_K = "flat GMM k candidate"
METHODS = "method fit"
FOLDS = "fold"
SPLIT = "split"
LATENCY_FRAMES = "latency frame"


def report(progress: Optional[ProgressCallback], stage: str, k: int, n: int) -> None:
    """Call ``progress(stage, k, n)`` unless ``progress`` is None or the stage has no steps.

    Parameters
    ----------
    progress : callable or None
        The caller's callback.
    stage : str
        The stage's name (one of this module's constants).
    k, n : int
        Steps done and steps in all.
    """
    if progress is not None and n > 0:
        progress(stage, int(k), int(n))


def shifted(progress: Optional[ProgressCallback], stage: str, done: int, total: int
            ) -> Optional[ProgressCallback]:
    """A callback for one part of a stage: its ``(stage, k, n)`` calls become
    ``(stage, done + k, total)`` on ``progress`` (e.g. the frames of one demonstration among all
    demonstrations' frames). Its first call (``k = 0``) is passed on only for the first part
    (``done = 0``), so the caller sees one stage. None when ``progress`` is None.

    Parameters
    ----------
    progress : callable or None
        The caller's callback.
    stage : str
        The stage this part belongs to; calls for other stages pass through unchanged.
    done : int
        Steps of the stage done before this part.
    total : int
        Steps of the whole stage.
    """
    if progress is None:
        return None

    def part(name: str, k: int, n: int) -> None:
        if name != stage:
            progress(name, k, n)
        elif k > 0 or done == 0:
            progress(stage, done + k, total)

    return part
