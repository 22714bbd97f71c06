"""Model files: a fitted :class:`segmenter.model.Segmenter` with what is needed to trust it.

Layout (``torch.save`` of plain data only: dicts, lists, str, int, float, bool, None, bytes and
tensors, read with ``torch.load(weights_only=True)`` and nothing allowlisted beyond torch's own)::

    format            "assistance-study/segmenter-model"
    format_version    2
    config            the SegmenterConfig as plain data
    feature_config    the part of it the features depend on (visual, autoencoder, kinematic)
    method            e.g. "hierarchical"
    segments          the vocabulary's segment names, in id order
    fingerprint       SHA-256 of the training arrays (segmenter.data.fingerprint)
    train_names       training demonstration names
    versions          python, torch, numpy, scikit-learn, segmenter format
    summary           chosen k's etc. (plain data)
    payload           the fitted Segmenter as tagged plain data (below)

The payload is the fitted Segmenter's objects written as plain data: each object as the name of
its class, one of :data:`MODEL_CLASSES` (the classes a fitted Segmenter is made of), and its
state; numpy arrays as dtype, shape and bytes; tensors as tensors; every container but a list as
a dict tagged ``"~"``. Loading rebuilds objects of those classes only, by ``cls.__new__`` and the
class's own ``__setstate__`` (no constructor, nothing named by the file runs), so a model file
cannot run code: one that holds anything ``weights_only`` refuses (a pickled object whose
``__reduce__`` would run code) or names another class is refused in one line. The header is read
and checked (format tag, version, feature config) before the payload is rebuilt. Format version 1
(whose payload was a Python pickle) is refused unread: refit the model.
"""
from __future__ import annotations

import importlib
import io
import os
import platform
import re
from collections import OrderedDict
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path
from typing import Any, Optional

import numpy as np
import sklearn
import torch

from segmenter.config import SegmenterConfig
from segmenter.errors import ModelFileError

FORMAT = "assistance-study/segmenter-model"
FORMAT_VERSION = 2

#: The classes a model file's payload may hold (``module:name``): what a fitted Segmenter of any
#: method is made of. Saving an object of another class is refused (add it here if it is plain
#: state); loading one is refused.
MODEL_CLASSES = (
    "segmenter.model:Segmenter",
    "segmenter.features:FeaturePipeline", "segmenter.features:VisualFeatureExtractor",
    "segmenter.features:KinematicStandardizer",
    "segmenter.autoencoder:Autoencoder", "segmenter.autoencoder:AENet",
    "segmenter.resnet:ResNet18", "segmenter.resnet:BasicBlock",
    "segmenter.config:SegmenterConfig", "segmenter.config:VisualConfig",
    "segmenter.config:AutoencoderConfig", "segmenter.config:KinematicConfig",
    "segmenter.config:ClusteringConfig", "segmenter.config:DecoderConfig",
    "segmenter.config:EvaluationConfig",
    "segmenter.decoding:TaskOrderDecoder",
    "segmenter.gmm:MixtureScorer", "segmenter.gmm:Selection",
    "segmenter.hierarchical:HierarchicalTSC",
    "segmenter.baselines:LabelledGMM", "segmenter.baselines:TransitionStateClustering",
    "segmenter.baselines:ElapsedTimePrior", "segmenter.baselines:GripperRule",
    "segmenter.baselines:SupervisedClassifier",
    "torch.nn:Conv2d", "torch.nn:BatchNorm2d", "torch.nn:ReLU", "torch.nn:MaxPool2d",
    "torch.nn:AdaptiveAvgPool2d", "torch.nn:Linear", "torch.nn:Sequential",
    "sklearn.linear_model:LogisticRegression", "sklearn.pipeline:Pipeline",
    "sklearn.preprocessing:StandardScaler", "sklearn.mixture:GaussianMixture",
    "sklearn.mixture:BayesianGaussianMixture",
)
#: numpy dtype kinds an array may have (no objects, no structured records).
_ARRAY_KINDS = frozenset("biufcmMSU")
_TAG = "~"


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
        "payload": _Encoder().encode(model),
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
    """The model file's header, checked for format and version (read with ``weights_only``:
    plain data and tensors only, nothing in the file runs)."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file")
    try:
        with open(path, "rb") as fh:
            obj = torch.load(io.BytesIO(fh.read()), map_location="cpu", weights_only=True)
    except Exception as exc:
        found = re.search(r"Unsupported global: GLOBAL ([\w.]+)", str(exc))
        if found:
            raise ModelFileError(f"{path} is not a segmenter model file: it holds a Python object "
                                 f"({found.group(1)[:80]}) beyond plain data and tensors, which "
                                 "is not loaded (it could run code)") from None
        raise ModelFileError(f"{path} is not a segmenter model file "
                             f"({type(exc).__name__})") from None
    if not isinstance(obj, dict) or obj.get("format") != FORMAT:
        got = obj.get("format") if isinstance(obj, dict) else type(obj).__name__
        raise ModelFileError(f"{path} is not a segmenter model file (format {got!r}, expected "
                             f"{FORMAT!r})")
    if obj.get("format_version") == 1:
        raise ModelFileError(f"{path} is a segmenter model file of format version 1, whose model "
                             "is a Python pickle; it is not loaded (unpickling can run any code): "
                             f"refit it (study fit) to write format version {FORMAT_VERSION}")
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
    from segmenter.model import Segmenter

    try:
        model = _Decoder().decode(header.get("payload"))
    except ModelFileError as exc:
        raise ModelFileError(f"{path}: the model payload is refused ({exc})") from None
    except Exception as exc:
        why = str(exc).splitlines()[0][:100] if str(exc) else ""
        raise ModelFileError(f"{path}: the model payload is unreadable "
                             f"({type(exc).__name__}{': ' + why if why else ''})") from None
    if not isinstance(model, Segmenter) or not hasattr(model, "model_"):
        raise ModelFileError(f"{path}: the model payload is not a fitted Segmenter "
                             f"({type(model).__name__})")
    model.file_header_ = {k: v for k, v in header.items() if k != "payload"}
    return model


# ------------------------------------------------------------------------------------------------
# The payload: a fitted Segmenter as tagged plain data
# ------------------------------------------------------------------------------------------------
@lru_cache(maxsize=1)
def _model_classes() -> dict[str, type]:
    """:data:`MODEL_CLASSES` by the name a payload gives them (``module.qualname``)."""
    out = {}
    for spec in MODEL_CLASSES:
        module, name = spec.split(":")
        cls = getattr(importlib.import_module(module), name)
        out[f"{cls.__module__}.{cls.__qualname__}"] = cls
    return out


class _Encoder:
    """An object graph -> plain data and tensors; refuses what :class:`_Decoder` would not
    rebuild."""

    def __init__(self) -> None:
        self.ids: dict[int, int] = {}     # id(obj) -> its node's id, for objects seen twice
        self.active: set[int] = set()     # objects being encoded (a cycle is refused)
        self.next_id = 0

    def encode(self, obj: Any) -> Any:
        if obj is None or type(obj) in (bool, int, float, str, bytes):
            return obj
        if isinstance(obj, np.generic):
            return {_TAG: "scalar", "dtype": _dtype_str(obj.dtype), "data": obj.tobytes()}
        if type(obj) in (torch.Tensor, torch.nn.Parameter):
            return obj
        if type(obj) is np.ndarray:
            a = np.ascontiguousarray(obj)
            return {_TAG: "ndarray", "dtype": _dtype_str(a.dtype), "shape": list(a.shape),
                    "data": a.tobytes()}
        if isinstance(obj, np.dtype):
            return {_TAG: "dtype", "dtype": _dtype_str(obj)}
        if type(obj) is list:
            return [self.encode(v) for v in obj]
        if type(obj) in (tuple, set, frozenset):
            return {_TAG: type(obj).__name__, "items": [self.encode(v) for v in obj]}
        if type(obj) in (dict, OrderedDict):
            return {_TAG: "dict" if type(obj) is dict else "odict",
                    "items": [[self.encode(k), self.encode(v)] for k, v in obj.items()]}
        return self._object(obj)

    def _object(self, obj: Any) -> dict:
        cls = type(obj)
        name = f"{cls.__module__}.{cls.__qualname__}"
        if _model_classes().get(name) is not cls:
            raise ModelFileError(f"cannot save a {name} in a model file: not one of the classes "
                                 "a model file may hold (segmenter.model_file.MODEL_CLASSES)")
        if id(obj) in self.ids:
            return {_TAG: "ref", "id": self.ids[id(obj)]}
        if id(obj) in self.active:
            raise ModelFileError(f"cannot save a model whose {name} refers back to itself")
        self.active.add(id(obj))
        node_id, self.next_id = self.next_id, self.next_id + 1
        state = self.encode(obj.__getstate__())
        self.active.discard(id(obj))
        self.ids[id(obj)] = node_id
        return {_TAG: "object", "class": name, "id": node_id, "state": state}


def _dtype_str(dtype: np.dtype) -> str:
    if dtype.kind not in _ARRAY_KINDS or dtype.fields is not None or dtype.hasobject:
        raise ModelFileError(f"cannot save a numpy array of dtype {dtype} in a model file "
                             "(numbers, booleans, dates and strings only)")
    return dtype.str


class _Decoder:
    """Plain data and tensors -> the object graph, rebuilding :data:`MODEL_CLASSES` only."""

    def __init__(self) -> None:
        self.objects: dict[int, Any] = {}

    def decode(self, node: Any) -> Any:
        if node is None or type(node) in (bool, int, float, str, bytes):
            return node
        if type(node) in (torch.Tensor, torch.nn.Parameter):
            return node
        if type(node) is list:
            return [self.decode(v) for v in node]
        if type(node) is not dict or not isinstance(node.get(_TAG), str):
            raise ModelFileError(f"it holds a {type(node).__name__} where a tagged value belongs")
        tag = node[_TAG]
        if tag in ("tuple", "set", "frozenset"):
            items = [self.decode(v) for v in _list(node, "items")]
            return {"tuple": tuple, "set": set, "frozenset": frozenset}[tag](items)
        if tag in ("dict", "odict"):
            out = {} if tag == "dict" else OrderedDict()
            for pair in _list(node, "items"):
                if type(pair) is not list or len(pair) != 2:
                    raise ModelFileError("a dict item is not a key and a value")
                out[self.decode(pair[0])] = self.decode(pair[1])
            return out
        if tag == "ndarray":
            dtype = _dtype(node)
            shape = _list(node, "shape")
            if not all(type(n) is int and n >= 0 for n in shape):
                raise ModelFileError(f"an array's shape {shape!r} is not a list of sizes")
            data = node.get("data")
            if type(data) is not bytes or len(data) != int(np.prod(shape, dtype=object)) * \
                    dtype.itemsize:
                raise ModelFileError(f"an array's bytes do not match its shape {shape} and "
                                     f"dtype {dtype}")
            return np.frombuffer(data, dtype=dtype).reshape(shape).copy()
        if tag == "scalar":
            dtype, data = _dtype(node), node.get("data")
            if type(data) is not bytes or len(data) != dtype.itemsize:
                raise ModelFileError(f"a numpy scalar's bytes do not match its dtype {dtype}")
            return np.frombuffer(data, dtype=dtype)[0]
        if tag == "dtype":
            return _dtype(node)
        if tag == "ref":
            if node.get("id") not in self.objects:
                raise ModelFileError(f"it refers to object {node.get('id')!r} before it is made")
            return self.objects[node["id"]]
        if tag == "object":
            return self._object(node)
        raise ModelFileError(f"it holds a value tagged {str(tag)[:40]!r}")

    def _object(self, node: dict) -> Any:
        name = node.get("class")
        cls = _model_classes().get(name) if isinstance(name, str) else None
        if cls is None:
            raise ModelFileError(f"it names the class {str(name)[:80]!r}, which a model file may "
                                 "not hold (segmenter.model_file.MODEL_CLASSES)")
        obj = cls.__new__(cls)
        state = self.decode(node.get("state"))
        if hasattr(obj, "__setstate__"):
            obj.__setstate__(state)
        elif isinstance(state, dict):
            obj.__dict__.update(state)
        else:
            raise ModelFileError(f"the state of a {name} is not a dict")
        if type(node.get("id")) is int:
            self.objects[node["id"]] = obj
        return obj


def _list(node: dict, key: str) -> list:
    value = node.get(key)
    if type(value) is not list:
        raise ModelFileError(f"a {node[_TAG]}'s {key} is not a list")
    return value


def _dtype(node: dict) -> np.dtype:
    try:
        dtype = np.dtype(str(node.get("dtype")))
    except (TypeError, ValueError):
        raise ModelFileError(f"{str(node.get('dtype'))[:40]!r} is not a numpy dtype") from None
    if dtype.kind not in _ARRAY_KINDS or dtype.fields is not None or dtype.hasobject:
        raise ModelFileError(f"an array has dtype {dtype} (numbers, booleans, dates and strings "
                             "only)")
    return dtype
