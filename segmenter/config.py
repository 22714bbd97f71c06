"""The segmenter's configuration schema (``protocols/segmenter/*.yaml``).

Dataclasses registered with Hydra's ConfigStore as ``segmenter/base_segmenter`` so an unknown key or
a wrong type fails at composition; ``__post_init__`` rejects a bad value with one line naming the
key, e.g. ``segmenter.visual.image_size=0 is invalid: must be >= 16``. The segmenter itself uses the
dataclasses directly, so it runs without Hydra (tests, notebooks).

Presets: ``paper`` (224x224 fp32 ResNet18, autoencoder to 128, the seed's settings) and ``fast``
(smaller frames and shorter training, for CI and the main job).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Optional

from segmenter.errors import SegmenterConfigError


def _require(cond: bool, key: str, value: Any, allowed: str) -> None:
    if not cond:
        raise SegmenterConfigError(f"segmenter.{key}={value!r} is invalid: {allowed}")


BACKBONE_TRAINING = ("supervised", "random", "frozen")
LR_SCHEDULES = ("onecycle", "constant")
COVARIANCE_TYPES = ("full", "diag", "tied", "spherical")
K1_RULES = ("bic", "silhouette_threshold")
DECODERS = ("task_order", "persistence", "argmax")


@dataclass
class VisualConfig:
    """The visual features: uint8 frame -> resize to ``image_size`` -> ResNet18 (512-d) -> AE code.

    ``weights``: path of a torchvision ResNet18 state dict (ImageNet); None: no ImageNet weights.
    ``backbone_training``: ``supervised`` trains (or fine-tunes, from ``weights``) the backbone on
    the training demonstrations' frames with segment labels; ``random`` uses a seeded random
    initialisation with batch-norm statistics from the training frames (no labels: the
    "learned without labels" baseline); ``frozen`` uses ``weights`` unchanged.

    Supervised training draws ``frames_per_epoch`` frames per epoch. Two options, off by
    default: ``augment_shift`` > 0 shifts each training image at random by up to that fraction
    of its side (edge pixels replicated), and ``lr_schedule="onecycle"`` warms up to ``lr`` over
    the first 15% of steps and then anneals (default ``constant``: Adam at ``lr`` throughout).
    Together they lifted one cross-validation fold where the backbone generalised badly (its
    own classifier on that fold's held-out demonstrations 0.65 -> 0.83), but across the other
    splits and datasets they did not beat the default
    (docs/experiments/2026-12-13-backbone-recipe.md), so
    they stay options.

    ``swa_fraction`` > 0 averages the backbone's weights, equally, over every optimisation step
    of the last ``swa_fraction`` of its training steps (stochastic weight averaging, Izmailov et
    al. 2018, with the constant learning rate the default schedule already has) and uses the
    average as the backbone; its batch-norm statistics are then recomputed for the averaged
    weights, so it needs ``recalibrate_batchnorm``. A fraction rather than a number of epochs,
    so that changing ``epochs`` never makes the preset invalid. The ``fast`` preset averages the
    last half (its last 3 of 6 epochs); the ``paper`` preset keeps the seed's recipe (0; not
    measured with averaging). Why: a single
    split moves by up to 0.08 with the backbone's training run, and an average of the weights
    along the end of the run is a flatter, less run-dependent solution than its last step, at no
    cost at prediction time. In covering cross-validation on four apparatus datasets (fast
    preset, 3 GMM seeds) it raised the supervised classifier on the same features, the bound on
    every method, on all four (0.946, 0.899, 0.911, 0.917 -> 0.952, 0.901, 0.916, 0.920) and
    the hierarchical model on three (mean 0.899 -> 0.906;
    docs/experiments/2026-12-15-weight-averaging.md).

    ``recalibrate_batchnorm`` (default on) recomputes every batch-norm layer's running mean and
    variance after supervised training, as a cumulative average over ``frames_per_epoch``
    training frames with the trained weights fixed (no labels, no gradient). Batch norm's
    running statistics are an exponential average (momentum 0.1) taken while the weights were
    still moving; at the end of a short run at a constant learning rate they lag the final
    weights, so the network in eval mode (how every feature is computed) is not the network
    that was trained. The mismatch depends on the training run: on one cross-validation fold
    three seeds' backbones classified their own training frames 0.94, 0.85 and 0.77 in eval
    mode and held-out frames 0.83, 0.71 and 0.60; recalibrated, 0.93-0.96 and 0.82-0.86
    (docs/experiments/2026-12-13-batchnorm-recalibration-and-naming-rule.md). Off reproduces models
    fit before the option existed.
    """

    enabled: bool = True
    image_size: int = 224
    weights: Optional[str] = None
    backbone_training: str = "supervised"
    epochs: int = 3
    lr: float = 1e-3
    batch_size: int = 32
    #: Frames drawn (with replacement across epochs) per backbone training epoch; 0: all.
    frames_per_epoch: int = 1500
    #: Largest random translation of a training image, as a fraction of its side; 0: none.
    augment_shift: float = 0.0
    lr_schedule: str = "constant"
    recalibrate_batchnorm: bool = True
    #: Fraction of backbone training steps, at the end, whose weights are averaged; 0: off.
    swa_fraction: float = 0.0

    def __post_init__(self) -> None:
        _require(self.image_size >= 16, "visual.image_size", self.image_size, "must be >= 16")
        _require(self.image_size <= 1024, "visual.image_size", self.image_size, "must be <= 1024")
        _require(self.backbone_training in BACKBONE_TRAINING, "visual.backbone_training",
                 self.backbone_training, f"allowed: {', '.join(BACKBONE_TRAINING)}")
        _require(not (self.backbone_training == "frozen" and not self.weights),
                 "visual.backbone_training", self.backbone_training,
                 "'frozen' needs visual.weights (a ResNet18 state dict path)")
        _require(self.epochs >= 0, "visual.epochs", self.epochs, "must be >= 0")
        _require(self.lr > 0, "visual.lr", self.lr, "must be > 0")
        _require(self.batch_size >= 1, "visual.batch_size", self.batch_size, "must be >= 1")
        _require(self.frames_per_epoch >= 0, "visual.frames_per_epoch", self.frames_per_epoch,
                 "must be >= 0 (0: all frames)")
        _require(0 <= self.augment_shift <= 0.5, "visual.augment_shift", self.augment_shift,
                 "must be in [0, 0.5] (a fraction of the image side)")
        _require(self.lr_schedule in LR_SCHEDULES, "visual.lr_schedule", self.lr_schedule,
                 f"allowed: {', '.join(LR_SCHEDULES)}")
        _require(0 <= self.swa_fraction <= 1, "visual.swa_fraction", self.swa_fraction,
                 "must be in [0, 1] (a fraction of the backbone's training steps)")
        _require(self.swa_fraction == 0 or self.recalibrate_batchnorm, "visual.swa_fraction",
                 self.swa_fraction, "needs visual.recalibrate_batchnorm=true (averaged weights "
                 "need batch-norm statistics of their own)")


@dataclass
class AutoencoderConfig:
    """The autoencoder 512 -> hidden -> code_dim -> reversed hidden -> 512 (ReLU, RMSprop, MSE).

    ``tune_trials`` > 0 tunes lr, batch size and weight decay with Optuna (TPE) on a validation
    part (``val_fraction`` of the training demonstrations, whole demonstrations) before the final
    fit on all training demonstrations.
    """

    code_dim: int = 128
    hidden: list[int] = field(default_factory=lambda: [256, 256, 448])
    lr: float = 1e-3
    epochs: int = 60
    batch_size: int = 64
    weight_decay: float = 0.0
    val_fraction: float = 0.2
    tune_trials: int = 0
    tune_epochs: int = 30

    def __post_init__(self) -> None:
        _require(self.code_dim >= 1, "autoencoder.code_dim", self.code_dim, "must be >= 1")
        _require(len(self.hidden) >= 1 and all(int(h) >= 1 for h in self.hidden),
                 "autoencoder.hidden", list(self.hidden), "must be a non-empty list of sizes >= 1")
        _require(self.lr > 0, "autoencoder.lr", self.lr, "must be > 0")
        _require(self.epochs >= 1, "autoencoder.epochs", self.epochs, "must be >= 1")
        _require(self.batch_size >= 1, "autoencoder.batch_size", self.batch_size, "must be >= 1")
        _require(self.weight_decay >= 0, "autoencoder.weight_decay", self.weight_decay,
                 "must be >= 0")
        _require(0 < self.val_fraction < 1, "autoencoder.val_fraction", self.val_fraction,
                 "must be in (0, 1)")
        _require(self.tune_trials >= 0, "autoencoder.tune_trials", self.tune_trials,
                 "must be >= 0")
        _require(self.tune_epochs >= 1, "autoencoder.tune_epochs", self.tune_epochs,
                 "must be >= 1")


@dataclass
class KinematicConfig:
    """Kinematic features: the named fields, standardized with training statistics.

    ``canonical_quaternion`` flips q to -q where w < 0 (the same orientation), so the sign
    ambiguity does not split clusters.
    """

    enabled: bool = True
    fields: list[str] = field(default_factory=lambda: [
        "tip_x", "tip_y", "tip_z", "vel_x", "vel_y", "vel_z", "angvel_x", "angvel_y", "angvel_z",
        "quat_w", "quat_x", "quat_y", "quat_z", "grip"])
    canonical_quaternion: bool = True

    def __post_init__(self) -> None:
        from contracts.kinematics import KINEMATIC_FIELDS

        bad = [f for f in self.fields if f not in KINEMATIC_FIELDS]
        _require(not bad, "kinematic.fields", list(self.fields),
                 f"unknown field(s) {bad}; allowed: {', '.join(KINEMATIC_FIELDS)}")
        _require(len(self.fields) >= 1, "kinematic.fields", list(self.fields),
                 "must name at least one field")


@dataclass
class ClusteringConfig:
    """The hierarchical clustering (and the clustering baselines).

    k is chosen per level by silhouette score over [k_min, k_max]; k = 1 (where k_min = 1) is
    decided by ``k1_rule``: ``bic`` picks 1 when a single Gaussian has a BIC no worse than the best
    silhouette k, ``silhouette_threshold`` when the best silhouette is below
    ``k1_silhouette_threshold``. A (sub-)cluster with fewer than ``min_cluster_frames`` frames is
    not split further.

    ``covariance_type`` defaults to ``diag``: full covariances of 128-d codes from a few thousand
    frames are ill-determined (8,256 covariance parameters per component), BIC then picks k = 1
    for every visual node and the silhouette k = 2, and fitting k = 2..12 takes minutes per node;
    on the synthetic benchmark diag was both more accurate on held-out demonstrations and about
    40x faster (``full`` stays an option).

    ``visual_k_max`` is 20: with 12 the silhouette chose the cap on every apparatus split (a
    binding cap), and in 3-fold leave-demonstrations-out cross-validation on the main job's
    recordings (fast preset, 3 GMM seeds) held-out accuracy with task-order decoding rose from
    0.896 to 0.918 (32: 0.916).

    ``name_every_segment`` (default on) applies to the level whose clusters name the segments
    (the hierarchical model's visual level, through the leaves built under it, and every flat
    mixture): the k that silhouette (and the k = 1 rule) prefers is kept only if the model built
    on it names every segment of the training labels (each is the majority of some leaf);
    otherwise the next k by silhouette is tried. Why: the silhouette favours the coarsest split,
    and the task has one, its two halves. On one apparatus fold the visual codes' silhouette
    peaked at both k = 2 (about 0.36) and k = 17-20 (0.35-0.38), the mixture's seed decided
    which won, and at k = 2 the hierarchical model had 6 leaves for 9 segments and held-out
    accuracy fell to 0.47 (flat GMM: 0.39). Off: the k the silhouette prefers, as the seed.
    Inside each visual cluster the kinematic level must likewise name every segment holding at
    least ``min_cluster_frames`` of the cluster's training frames: a visual cluster that mixed
    five segments (grasp, transport and place of both halves, where the tool looks alike) kept
    the silhouette's k = 2, so three of them could never be predicted there; on six cached
    apparatus folds this rule raised held-out accuracy from 0.878 to 0.885 and lowered it on
    none.
    """

    visual_k_min: int = 1
    visual_k_max: int = 20
    kinematic_k_min: int = 1
    kinematic_k_max: int = 4
    flat_k_max: int = 24
    covariance_type: str = "diag"
    kinematic_covariance_type: Optional[str] = None
    reg_covar: float = 1e-3
    max_iter: int = 100
    n_init: int = 1
    k1_rule: str = "bic"
    k1_silhouette_threshold: float = 0.1
    silhouette_max_samples: int = 2000
    min_cluster_frames: int = 10
    name_every_segment: bool = True

    def __post_init__(self) -> None:
        for lvl in ("visual", "kinematic"):
            lo, hi = getattr(self, f"{lvl}_k_min"), getattr(self, f"{lvl}_k_max")
            _require(lo >= 1, f"clustering.{lvl}_k_min", lo, "must be >= 1")
            _require(hi >= lo, f"clustering.{lvl}_k_max", hi, f"must be >= {lvl}_k_min ({lo})")
            _require(hi <= 64, f"clustering.{lvl}_k_max", hi, "must be <= 64 (the cap)")
        _require(2 <= self.flat_k_max <= 128, "clustering.flat_k_max", self.flat_k_max,
                 "must be in 2..128")
        _require(self.covariance_type in COVARIANCE_TYPES, "clustering.covariance_type",
                 self.covariance_type, f"allowed: {', '.join(COVARIANCE_TYPES)}")
        _require(self.kinematic_covariance_type is None
                 or self.kinematic_covariance_type in COVARIANCE_TYPES,
                 "clustering.kinematic_covariance_type", self.kinematic_covariance_type,
                 f"allowed: null (covariance_type's) or {', '.join(COVARIANCE_TYPES)}")
        _require(self.reg_covar > 0, "clustering.reg_covar", self.reg_covar, "must be > 0")
        _require(self.max_iter >= 1, "clustering.max_iter", self.max_iter, "must be >= 1")
        _require(self.n_init >= 1, "clustering.n_init", self.n_init, "must be >= 1")
        _require(self.k1_rule in K1_RULES, "clustering.k1_rule", self.k1_rule,
                 f"allowed: {', '.join(K1_RULES)}")
        _require(-1 <= self.k1_silhouette_threshold <= 1, "clustering.k1_silhouette_threshold",
                 self.k1_silhouette_threshold, "must be in [-1, 1]")
        _require(self.silhouette_max_samples >= 10, "clustering.silhouette_max_samples",
                 self.silhouette_max_samples, "must be >= 10")
        _require(self.min_cluster_frames >= 2, "clustering.min_cluster_frames",
                 self.min_cluster_frames, "must be >= 2")


@dataclass
class DecoderConfig:
    """How per-frame predictions become the online segment (see :mod:`segmenter.decoding`).

    ``task_order``: a left-to-right hidden Markov filter (stay, forward up to ``max_skip``, or
    back to reach after a drop), transition and emission tables counted on the training
    demonstrations, ``emission_floor`` of uniform mixed into the emissions; ``persistence``: move
    to an allowed segment once predicted for ``switch_frames`` consecutive frames; ``argmax``:
    the raw per-frame prediction. ``drop_returns_to``: per segment id, where a drop returns
    (None: the seed task's rule, ids 0..4 back to 0 and 5..8 back to 5, for a 9-segment
    vocabulary; else back to 0). ``min_duration_fraction`` f > 0 gives each segment a minimum
    duration in the ``task_order`` filter, f times its shortest occurrence in the training
    labels (0: none, the plain HMM of sessions before 7). The default 0.5 was the one value
    tried: the filter had raced from place_right through three segments to transport_left in
    four frames where the two look alike; on the same fitted models of four datasets' covering
    CV it raised the hierarchical model on all four (+0.007 to +0.015) and the flat GMM on all
    four (+0.003 to +0.010) (docs/experiments/2026-12-15-minimum-segment-durations.md).
    """

    mode: str = "task_order"
    switch_frames: int = 3
    max_skip: int = 1
    start_segment: int = 0
    emission_floor: float = 0.05
    drop_returns_to: Optional[list[int]] = None
    min_duration_fraction: float = 0.5

    def __post_init__(self) -> None:
        _require(self.mode in DECODERS, "decoder.mode", self.mode,
                 f"allowed: {', '.join(DECODERS)}")
        _require(self.switch_frames >= 1, "decoder.switch_frames", self.switch_frames,
                 "must be >= 1")
        _require(self.max_skip >= 1, "decoder.max_skip", self.max_skip, "must be >= 1")
        _require(self.start_segment >= 0, "decoder.start_segment", self.start_segment,
                 "must be >= 0")
        _require(0 < self.emission_floor < 1, "decoder.emission_floor", self.emission_floor,
                 "must be in (0, 1)")
        _require(0 <= self.min_duration_fraction <= 1, "decoder.min_duration_fraction",
                 self.min_duration_fraction, "must be in [0, 1] (a fraction of the shortest "
                 "training occurrence of each segment)")


@dataclass
class EvaluationConfig:
    """``study evaluate``: the seed's split (``n_test`` demonstrations held out, chosen with
    ``split_seed``), or leave-demonstrations-out cross-validation with ``cv_folds`` > 1 folds;
    transition tolerance in seconds; online frames for the latency table.

    ``stratify_by``: recording conditions (``Demonstration.conditions``) that every training
    part must cover wherever its test part has them (:mod:`segmenter.splits`); ``[]`` splits
    purely at random, as sessions before this option did."""

    n_test: int = 5
    min_train: int = 2
    split_seed: int = 0
    cv_folds: int = 0
    tolerance_s: float = 1.0
    latency_frames: int = 1000
    methods: list[str] = field(default_factory=lambda: ["all"])
    stratify_by: list[str] = field(default_factory=lambda: ["origin", "target", "had_drop"])

    def __post_init__(self) -> None:
        _require(self.n_test >= 1, "evaluation.n_test", self.n_test, "must be >= 1")
        _require(self.min_train >= 1, "evaluation.min_train", self.min_train, "must be >= 1")
        _require(self.cv_folds == 0 or self.cv_folds >= 2, "evaluation.cv_folds", self.cv_folds,
                 "must be 0 (single split) or >= 2")
        _require(self.tolerance_s > 0, "evaluation.tolerance_s", self.tolerance_s, "must be > 0")
        _require(self.latency_frames >= 1, "evaluation.latency_frames", self.latency_frames,
                 "must be >= 1")


@dataclass
class SegmenterConfig:
    """The whole segmenter: features, clustering, online decoding and evaluation settings."""

    preset: str = "paper"
    seed: int = 0
    visual: VisualConfig = field(default_factory=VisualConfig)
    autoencoder: AutoencoderConfig = field(default_factory=AutoencoderConfig)
    kinematic: KinematicConfig = field(default_factory=KinematicConfig)
    clustering: ClusteringConfig = field(default_factory=ClusteringConfig)
    decoder: DecoderConfig = field(default_factory=DecoderConfig)
    evaluation: EvaluationConfig = field(default_factory=EvaluationConfig)

    def __post_init__(self) -> None:
        _require(bool(self.preset), "preset", self.preset, "must be a non-empty name")
        _require(self.visual.enabled or self.kinematic.enabled, "visual.enabled",
                 self.visual.enabled, "visual and kinematic features cannot both be off")

    def feature_config(self) -> dict:
        """The part of the config a fitted model's features depend on (compared on load)."""
        return {"visual": asdict(self.visual), "autoencoder": asdict(self.autoencoder),
                "kinematic": asdict(self.kinematic)}


def config_from_dict(d: dict) -> SegmenterConfig:
    """Build (and validate) a :class:`SegmenterConfig` from plain data, e.g. a model file's."""
    d = dict(d)
    parts = {"visual": VisualConfig, "autoencoder": AutoencoderConfig,
             "kinematic": KinematicConfig, "clustering": ClusteringConfig,
             "decoder": DecoderConfig, "evaluation": EvaluationConfig}
    for key, cls in parts.items():
        if key in d and isinstance(d[key], dict):
            d[key] = cls(**d[key])
    return SegmenterConfig(**d)


def register(cs) -> None:
    """Store the schema in Hydra's ConfigStore: group ``segmenter``, name ``base_segmenter``."""
    cs.store(group="segmenter", name="base_segmenter", node=SegmenterConfig)


def preset_dir():
    """Where the preset YAML files live (``protocols/segmenter``, also inside an install)."""
    from importlib import resources

    return resources.files("protocols") / "segmenter"


def load_preset(name_or_path: str, overrides: Optional[list[str]] = None) -> SegmenterConfig:
    """A preset (``paper``, ``fast``, or a YAML path) merged onto the schema, with dotlist
    overrides (``["visual.image_size=96"]``), validated; without Hydra (library use, benchmarks).

    Errors (unknown key, wrong type, bad value) are one-line :class:`SegmenterConfigError`s.
    """
    import os

    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    if name_or_path.endswith((".yaml", ".yml")) or os.sep in name_or_path:
        path = name_or_path
        text = open(path).read() if os.path.isfile(path) else None
    else:
        res = preset_dir() / f"{name_or_path}.yaml"
        text = res.read_text() if res.is_file() else None
        path = str(res)
    if text is None:
        raise SegmenterConfigError(f"segmenter={name_or_path!r} is invalid: no preset file "
                                   f"{path}")
    try:
        raw = OmegaConf.create(text)
        if "defaults" in raw:
            raw.pop("defaults")
        merged = OmegaConf.merge(OmegaConf.structured(SegmenterConfig), raw,
                                 OmegaConf.from_dotlist(list(overrides or [])))
        return OmegaConf.to_object(merged)
    except SegmenterConfigError:
        raise
    except OmegaConfBaseException as exc:
        cause = exc.__cause__ if isinstance(exc.__cause__, SegmenterConfigError) else None
        if cause is not None:
            raise cause from None
        raise SegmenterConfigError(f"segmenter preset {name_or_path!r}: "
                                   f"{str(exc).splitlines()[0]}") from None
