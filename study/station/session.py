"""One trial at the station, for the session runner: ready screen, the trial in the window, the
trial-complete screen, and whether the session goes on."""
from __future__ import annotations

from typing import Callable, Optional

from study.sim.config import AssistanceConfig
from study.sim.episode import TrialResult, TrialSpec, run_episode
from study.station.async_segmenter import AsyncSegmenter
from study.station.operator import DeviceOperator


def run_station_trial(apparatus, spec: TrialSpec, operator: DeviceOperator,
                      assistance_cfg: AssistanceConfig, segmenter=None, *,
                      k: Optional[int] = None, n: Optional[int] = None,
                      threaded_segmenter: bool = True,
                      on_step: Optional[Callable[[float, dict], None]] = None,
                      phase: Optional[str] = None,
                      ) -> tuple[TrialResult, bool]:
    """Run trial ``k`` of ``n`` with a person at the station. A segmenter runs in its own thread
    (:class:`AsyncSegmenter`) unless ``threaded_segmenter`` is False, so the view never waits for
    it. Returns the result (aborted trials included: outcome ``aborted`` with its reason) and
    whether the session goes on (False when the experimenter stops it on the complete screen or the
    window was closed). ``phase`` (``familiarisation`` or ``test``) puts the practice banner on
    familiarisation trials; the trial's pegs are marked in the view (``apparatus.view``)."""
    st = operator.station
    st.set_trial(k, n)
    st.phase = phase
    operator.set_task(spec.origin, spec.target)
    st.assist_shown = False  # fed by on_step from here on
    seg = segmenter
    wrapped = False
    if seg is not None and threaded_segmenter and not isinstance(seg, AsyncSegmenter):
        seg = AsyncSegmenter(seg)
        wrapped = True

    def _on_step(t: float, info: dict) -> None:
        st.on_step(t, info)
        if on_step is not None:
            on_step(t, info)

    try:
        record = run_episode(apparatus, spec, operator, assistance_cfg, segmenter=seg,
                             on_step=_on_step)
    finally:
        if wrapped:
            seg.close()
    go_on = st.complete_screen(record.manifest)
    return record, go_on
