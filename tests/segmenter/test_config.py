"""The config schema, its presets and its one-line value errors."""
from __future__ import annotations

import os

import pytest
from omegaconf import OmegaConf

from segmenter.config import (SegmenterConfig, VisualConfig, ClusteringConfig, DecoderConfig,
                              load_preset, register)
from segmenter.errors import SegmenterConfigError

PROTOCOLS = os.path.join(os.path.dirname(__file__), "..", "..", "protocols")


@pytest.mark.parametrize("name", ["paper", "fast"])
def test_presets_load_and_validate(name):
    cfg = load_preset(name)
    assert isinstance(cfg, SegmenterConfig)
    assert cfg.preset == name
    assert cfg.autoencoder.code_dim == 128
    assert list(cfg.autoencoder.hidden) == [256, 256, 448]


def test_paper_preset_is_the_seed():
    cfg = load_preset("paper")
    assert cfg.visual.image_size == 224
    assert cfg.evaluation.n_test == 5
    assert load_preset("fast").visual.image_size < cfg.visual.image_size


def test_value_error_is_one_line_naming_the_key():
    with pytest.raises(SegmenterConfigError) as e:
        VisualConfig(image_size=0)
    assert str(e.value) == "segmenter.visual.image_size=0 is invalid: must be >= 16"
    with pytest.raises(SegmenterConfigError, match=r"segmenter\.clustering\.visual_k_max=1 "):
        ClusteringConfig(visual_k_min=2, visual_k_max=1)
    with pytest.raises(SegmenterConfigError, match="allowed: bic, silhouette_threshold"):
        ClusteringConfig(k1_rule="aic")
    with pytest.raises(SegmenterConfigError, match=r"visual\.augment_shift=0\.7 .*\[0, 0\.5\]"):
        VisualConfig(augment_shift=0.7)
    with pytest.raises(SegmenterConfigError, match="allowed: onecycle, constant"):
        VisualConfig(lr_schedule="cosine")
    with pytest.raises(SegmenterConfigError, match=r"visual\.swa_fraction=1\.5 .*\[0, 1\]"):
        VisualConfig(swa_fraction=1.5)
    with pytest.raises(SegmenterConfigError,
                       match=r"clustering\.kinematic_covariance_type='dense' .*allowed: null"):
        ClusteringConfig(kinematic_covariance_type="dense")
    with pytest.raises(SegmenterConfigError, match=r"decoder\.min_duration_fraction=-0\.1 "):
        DecoderConfig(min_duration_fraction=-0.1)
    with pytest.raises(SegmenterConfigError, match="swa_fraction=0.5 .*recalibrate_batchnorm=true"):
        VisualConfig(swa_fraction=0.5, recalibrate_batchnorm=False)
    assert load_preset("fast", ["visual.epochs=1"]).visual.swa_fraction == 0.5  # still valid


def test_overrides_and_unknown_keys():
    assert load_preset("fast", ["visual.image_size=96"]).visual.image_size == 96
    with pytest.raises(SegmenterConfigError) as e:
        load_preset("fast", ["visual.image_size=8"])
    assert "\n" not in str(e.value) and "image_size=8" in str(e.value)
    with pytest.raises(SegmenterConfigError, match="bogus"):
        load_preset("fast", ["visual.bogus=1"])
    with pytest.raises(SegmenterConfigError, match="no preset file"):
        load_preset("nonexistent")


def test_hydra_composition_with_registered_schema():
    from hydra import compose, initialize_config_dir
    from hydra.core.config_store import ConfigStore
    from hydra.errors import ConfigCompositionException

    register(ConfigStore.instance())
    with initialize_config_dir(config_dir=os.path.abspath(PROTOCOLS), version_base="1.3"):
        cfg = compose(overrides=["+segmenter=fast", "segmenter.clustering.visual_k_max=6"])
        obj = OmegaConf.to_object(cfg.segmenter)
        assert isinstance(obj, SegmenterConfig) and obj.clustering.visual_k_max == 6
        with pytest.raises(ConfigCompositionException):
            compose(overrides=["+segmenter=paper", "segmenter.visual.nokey=1"])
        bad = compose(overrides=["+segmenter=paper", "segmenter.visual.image_size=0"])
        with pytest.raises(SegmenterConfigError, match="image_size=0 is invalid"):
            OmegaConf.to_object(bad.segmenter)


def test_segmenter_never_imports_study():
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[2] / "segmenter"
    for path in root.glob("*.py"):
        text = path.read_text()
        assert "import study" not in text and "from study" not in text, path.name
