"""A NASA-TLX response model for synthetic participants (so a whole study runs headless).

The model sees **only what was observed in the block's trials** (:class:`BlockObservations`: number
of trials, mean completion time, orientation corrections, drops and regrasps per trial) plus the
participant's own traits drawn from a seeded Generator. It never receives the condition label, the
assistance state or the segmenter's output: if assisted blocks get lower workload ratings it is
because they went faster or with fewer corrections, not because they were labelled assisted.
Forms it produces are stored with ``source = 'model'`` and ``model_output = 1``, with the model's
parameters, inputs and traits (``model_json``), so they are never mistaken for a person's;
:func:`study.session.model_forms.model_form` takes a block's form from the model and stores it
that way (the model takes observations and returns forms; storing them is its caller's job).

Ratings. With ``T`` the mean completion time of the block, ``C`` the mean orientation corrections
per trial, ``D`` and ``R`` the mean drops and regrasps per trial::

    time_term  = log2(T / reference_time_s)          (0 at the reference, +1 when twice as long)
    corr_term  = C / reference_corrections
    error_term = D + regrasp_weight * R
    rating_s   = base_s + s_p * (time_gain_s * time_term + corr_gain_s * corr_term
                                 + error_gain_s * error_term)
                 + offset_p + bias_{p,s} + noise

``s_p`` (log-normal, SD ``sensitivity_sd``), ``offset_p`` (normal, SD ``offset_sd``) and
``bias_{p,s}`` (normal, SD ``bias_sd``) are the participant's traits; ``noise`` is per form (normal,
SD ``noise_sd``). The result is clipped to 0-100 and rounded as the declared form records a
rating (:mod:`contracts.tlx_form`): to the nearest multiple of 5 like a mark on the paper scale
(the default), to a whole number (``step1``), or to 0.1 like a mark on a 100 mm line read to the
millimetre (``continuous``). Performance runs Good (0) to Poor (100), so slower, error-prone blocks
rate it higher (worse), as people do.

Weights. Each participant has a stable importance ``u_{p,s}`` per scale (normal, SD
``importance_sd``); in a block a scale's utility is ``u_{p,s} + rating_gain * (rating_s - 50) / 50``
(scales that were high in this block feel more important). The 15 pairs are presented in a random
order with random sides, as to a person, and each pick follows a Bradley-Terry choice:
``P(a over b) = 1 / (1 + exp(-(U_a - U_b) / temperature))``. The raw TLX has no comparisons, so
none are drawn; a score-only form records what the full form gives (the WWL when weighted, the
raw TLX when raw) and nothing else.

The coefficients are set so that a block at the reference time with few corrections lands near the
middle of the seed's reported range (WWL about 40-55 unassisted); they are fixed here, documented,
and never fitted to any study's outcome.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Mapping, Optional

import numpy as np

from contracts.tlx_form import DEFAULT_FORM, TlxFormSpec
from study.tlx.scales import KEYS, Pick, TlxForm, presentation


MODEL_NAME = "tlx-response-model"
MODEL_VERSION = 1
#: Added to seed sequences so the TLX model's random streams never coincide with others.
TLX_STREAM = 0x7C1A


@dataclass(frozen=True)
class BlockObservations:
    """What was observed in one block's trials (the final attempt of each planned trial).

    The model's only input besides the participant's traits; there is deliberately no condition.
    """

    n_trials: int
    mean_completion_time_s: float
    orientation_corrections_per_trial: float = 0.0
    drops_per_trial: float = 0.0
    regrasps_per_trial: float = 0.0

    def __post_init__(self) -> None:
        if self.n_trials < 1:
            raise ValueError("a block's observations need at least one trial")
        for name in ("mean_completion_time_s", "orientation_corrections_per_trial",
                     "drops_per_trial", "regrasps_per_trial"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}={v!r} must be finite and >= 0")
        if self.mean_completion_time_s <= 0:
            raise ValueError("mean_completion_time_s must be > 0")


def _per_scale(**values: float) -> dict[str, float]:
    assert set(values) == set(KEYS)
    return {k: values[k] for k in KEYS}


@dataclass
class TlxModelConfig:
    """Parameters of the response model (see the module docstring)."""

    reference_time_s: float = 60.0
    reference_corrections: float = 8.0
    regrasp_weight: float = 0.5
    base: dict[str, float] = field(default_factory=lambda: _per_scale(
        mental=45.0, physical=30.0, temporal=35.0, performance=25.0, effort=45.0,
        frustration=20.0))
    time_gain: dict[str, float] = field(default_factory=lambda: _per_scale(
        mental=20.0, physical=10.0, temporal=18.0, performance=15.0, effort=20.0,
        frustration=15.0))
    corr_gain: dict[str, float] = field(default_factory=lambda: _per_scale(
        mental=15.0, physical=12.0, temporal=6.0, performance=6.0, effort=14.0,
        frustration=14.0))
    error_gain: dict[str, float] = field(default_factory=lambda: _per_scale(
        mental=8.0, physical=5.0, temporal=6.0, performance=15.0, effort=8.0,
        frustration=18.0))
    sensitivity_sd: float = 0.25
    offset_sd: float = 8.0
    bias_sd: float = 8.0
    noise_sd: float = 4.0
    importance_sd: float = 0.8
    rating_gain: float = 1.0
    temperature: float = 0.5

    def __post_init__(self) -> None:
        for name in ("base", "time_gain", "corr_gain", "error_gain"):
            d = getattr(self, name)
            if set(d) != set(KEYS):
                raise ValueError(f"tlx_model.{name} needs exactly the keys {', '.join(KEYS)}")
        for name in ("reference_time_s", "reference_corrections", "temperature"):
            if getattr(self, name) <= 0:
                raise ValueError(f"tlx_model.{name} must be > 0")


@dataclass(frozen=True)
class ParticipantTraits:
    sensitivity: float
    offset: float
    bias: Mapping[str, float]
    importance: Mapping[str, float]

    def to_dict(self) -> dict:
        return {"sensitivity": self.sensitivity, "offset": self.offset, "bias": dict(self.bias),
                "importance": dict(self.importance)}


def participant_rng(study_seed: int, participant_index: int) -> np.random.Generator:
    """The Generator of a participant's traits."""
    return np.random.default_rng([int(study_seed), int(participant_index), TLX_STREAM])


def block_rng(study_seed: int, participant_index: int, block: int) -> np.random.Generator:
    """The Generator of one block's form (noise, presentation order, picks)."""
    return np.random.default_rng([int(study_seed), int(participant_index), TLX_STREAM, int(block)])


class TlxResponseModel:
    """``traits(rng)`` once per participant, then ``respond(observations, traits, rng)`` per block.

    ``respond`` takes no condition: the model cannot see it.

    Parameters
    ----------
    config : TlxModelConfig, optional
        The model's parameters (default: the documented ones).
    form : TlxFormSpec
        The NASA-TLX form its answers are recorded in (default: the manual's).
    """

    def __init__(self, config: Optional[TlxModelConfig] = None, *,
                 form: TlxFormSpec = DEFAULT_FORM) -> None:
        self.config = config or TlxModelConfig()
        self.form = form

    def traits(self, rng: np.random.Generator) -> ParticipantTraits:
        c = self.config
        sensitivity = float(np.exp(rng.normal(0.0, c.sensitivity_sd)))
        offset = float(rng.normal(0.0, c.offset_sd))
        bias = {k: float(v) for k, v in zip(KEYS, rng.normal(0.0, c.bias_sd, size=len(KEYS)))}
        importance = {k: float(v) for k, v in
                      zip(KEYS, rng.normal(0.0, c.importance_sd, size=len(KEYS)))}
        return ParticipantTraits(sensitivity, offset, bias, importance)

    def expected_ratings(self, obs: BlockObservations,
                         traits: ParticipantTraits) -> dict[str, float]:
        """Ratings before per-form noise, clipping and rounding."""
        c = self.config
        time_term = math.log2(obs.mean_completion_time_s / c.reference_time_s)
        corr_term = obs.orientation_corrections_per_trial / c.reference_corrections
        error_term = obs.drops_per_trial + c.regrasp_weight * obs.regrasps_per_trial
        out = {}
        for k in KEYS:
            load = (c.time_gain[k] * time_term + c.corr_gain[k] * corr_term
                    + c.error_gain[k] * error_term)
            out[k] = c.base[k] + traits.sensitivity * load + traits.offset + traits.bias[k]
        return out

    def respond(self, obs: BlockObservations, traits: ParticipantTraits,
                rng: np.random.Generator) -> tuple[TlxForm, dict]:
        """One form for one block, in the model's declared form; returns the form and the
        provenance to store as model_json."""
        c = self.config
        spec = self.form
        expected = self.expected_ratings(obs, traits)
        noise = rng.normal(0.0, c.noise_sd, size=len(KEYS))
        ratings = {}
        for k, e in zip(KEYS, noise):
            ratings[k] = _recorded(float(np.clip(expected[k] + e, 0.0, 100.0)), spec)
        picks = []
        if spec.weighted:
            utility = {k: traits.importance[k] + c.rating_gain * (ratings[k] - 50) / 50
                       for k in KEYS}
            for order, (left, right) in enumerate(presentation(rng), start=1):
                p_left = 1.0 / (1.0 + math.exp(-(utility[left] - utility[right])
                                               / c.temperature))
                chosen = left if rng.random() < p_left else right
                picks.append(Pick(order, left, right, chosen))
        full = TlxForm(ratings, tuple(picks), TlxFormSpec(spec.resolution, spec.weighting))
        form = full if spec.per_scale else TlxForm.score_only(
            full.wwl if spec.weighted else full.raw_tlx, spec)
        provenance = {"model": MODEL_NAME, "model_version": MODEL_VERSION,
                      "config": asdict(c), "observations": asdict(obs),
                      "traits": traits.to_dict()}
        return form, provenance


def _recorded(v: float, spec: TlxFormSpec) -> int | float:
    """A rating as the form records it: a mark on the 5-step grid, a whole number, or a line
    read to 0.1."""
    if spec.step is None:
        return round(v, 1)
    return int(spec.step * round(v / spec.step))


