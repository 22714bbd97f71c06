"""Model files: a fitted :class:`segmenter.model.Segmenter` with what is needed to trust it.

Layout (``torch.save`` of a plain dict, readable with ``weights_only=True``)::

    format            "assistance-study/segmenter-model"
    format_version    1
    config            the SegmenterConfig as plain data
    feature_config    the part of it the features depend on (visual, autoencoder, kinematic)
    method            e.g. "hierarchical"
    segments          the vocabulary's segment names, in id order
    fingerprint       SHA-256 of the training arrays (segmenter.data.fingerprint)
    train_names       training demonstration names
    versions          python, torch, numpy, scikit-learn, segmenter format
    summary           chosen k's etc. (plain data)
    payload           bytes: the pickled fitted Segmenter

The header is read and checked (format tag, version, feature config) before the payload is
unpickled. Unpickling runs code from the file: load only model files you made or trust.
"""
from __future__ import annotations

import io
import os
import pickle
import platform
from dataclasses import asdict
from pathlib import Path
from typing import Optional

import numpy as np
import sklearn
import torch

from segmenter.config import SegmenterConfig
from segmenter.errors import ModelFileError

FORMAT = "assistance-study/segmenter-model"
FORMAT_VERSION = 1


def library_versions() -> dict:
    return {"python": platform.python_version(), "torch": str(torch.__version__),
            "numpy": str(np.__version__), "scikit-learn": str(sklearn.__version__),
            "format_version": FORMAT_VERSION}


def _plain(obj):
    """Summaries hold numpy scalars and dataclasses; make them plain for weights_only loading."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return repr(obj)


def save_model(model, path: str | os.PathLike) -> Path:
    """Write ``model`` (a fitted Segmenter) to ``path`` atomically; never overwrites a file."""
    from segmenter.model import Segmenter

    if not isinstance(model, Segmenter) or not hasattr(model, "model_"):
        raise ModelFileError("save_model needs a fitted Segmenter")
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"model file {path} already exists; refusing to overwrite it")
    cfg = model.cfg
    header = {
        "format": FORMAT, "format_version": FORMAT_VERSION, "config": asdict(cfg),
        "feature_config": cfg.feature_config(), "method": model.method,
        "segments": list(model.segments_), "fingerprint": model.fingerprint_,
        "train_names": list(model.train_names_), "versions": library_versions(),
        "summary": _plain(model.summary()),
        "payload": pickle.dumps(model, protocol=pickle.HIGHEST_PROTOCOL),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        torch.save(header, fh)
        fh.flush()
        os.fsync(fh.fileno())
    try:
        os.link(tmp, path)
    finally:
        os.unlink(tmp)
    return path


def read_header(path: str | os.PathLike) -> dict:
    """The model file's header (everything but the payload), checked for format and version."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file")
    try:
        with open(path, "rb") as fh:
            obj = torch.load(io.BytesIO(fh.read()), map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ModelFileError(f"{path} is not a segmenter model file "
                             f"({type(exc).__name__})") from None
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        got = obj.get("format") if isinstance(obj, dict) else type(obj).__name__
        raise ModelFileError(f"{path} is not a segmenter model file (format {got!r}, expected "
                             f"{FORMAT!r})")
    if obj.get("format_version") != FORMAT_VERSION:
        raise ModelFileError(f"{path} has segmenter model format version "
                             f"{obj.get('format_version')!r}; this code reads version "
                             f"{FORMAT_VERSION} only")
    return obj


def _first_difference(a, b, prefix: str) -> Optional[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _first_difference(a.get(k), b.get(k), f"{prefix}.{k}")
            if d:
                return d
        return None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        a, b = list(a), list(b)
    return None if a == b else f"{prefix}: the model has {a!r}, requested {b!r}"


#: Keys added to the schema with a default that is NOT the behaviour from before they existed:
#: a model saved without the key is read with the old behaviour here.
LEGACY_VALUES = {("visual", "recalibrate_batchnorm"): False}


def _stored_feature_config(header: dict) -> dict:
    """The model's feature config, with keys added to the schema since it was saved filled with
    the behaviour it was fit with: their default where that reproduces the behaviour from before
    the key existed (``visual.augment_shift=0``, ``visual.lr_schedule=constant``), otherwise the
    old value from :data:`LEGACY_VALUES` (a model without ``visual.recalibrate_batchnorm`` was
    not recalibrated). So an older model is compared as what it is rather than refused for a key
    it could not have had."""
    from segmenter.config import config_from_dict

    try:
        config = {part: dict(v) if isinstance(v, dict) else v
                  for part, v in header["config"].items()}
        for (part, key), old in LEGACY_VALUES.items():
            if isinstance(config.get(part), dict) and key not in config[part]:
                config[part][key] = old
        return config_from_dict(config).feature_config()
    except Exception:  # an unreadable config: compare the stored feature config as saved
        return header["feature_config"]


def load_model(path: str | os.PathLike, expected: Optional[SegmenterConfig] = None):
    """Load a Segmenter; with ``expected``, refuse a model whose feature config differs.

    Raises :class:`ModelFileError` with one line naming the file and the first differing key.
    """
    header = read_header(path)
    if expected is not None:
        diff = _first_difference(_stored_feature_config(header), expected.feature_config(),
                                 "segmenter")
        if diff:
            raise ModelFileError(f"{path} was fit with another feature configuration "
                                 f"({diff}); refit it or request the model's config")
    try:
        model = pickle.loads(header["payload"])
    except Exception as exc:
        raise ModelFileError(f"{path}: the model payload is unreadable "
                             f"({type(exc).__name__}: {str(exc)[:100]})") from None
    model.file_header_ = {k: v for k, v in header.items() if k != "payload"}
    return model
