"""The online transition segmenter of the seed paper (Yamada et al.): hierarchical transition
state clustering on ResNet18 + autoencoder visual features and kinematic features, its baselines,
online prediction with per-module timings, model files, metrics and the evaluation protocol.

Works on arrays (:class:`segmenter.data.Demonstration`) and the vocabulary's segment names; never
imports ``study``. Entry points::

    from segmenter import Segmenter, SegmenterConfig, Demonstration
    model = Segmenter(SegmenterConfig(), method="hierarchical").fit(train_demos, segment_names)
    online = model.online()            # reset(); step(frame, kinematics, t)
    save_model(model, "models/x.pt"); load_model("models/x.pt", expected=config)
    from segmenter.evaluate import evaluate  # the module's name: segmenter.evaluate is a module
    evaluate(demos, segment_names, config)   # Table I; latency_table(model, demos) Table II
"""
import os

# Reproducible MKL arithmetic (torch's CPU BLAS): with MKL_DYNAMIC on, MKL may run a GEMM on fewer
# threads than set when the machine is busy, which changes the summation order; over a training
# run such rounding differences grow into other features (one of four fits of a covering fold,
# made while another process was busy, gave visual codes up to 10.6 away from three other fits
# of the same code and data, which agreed exactly). Intel's
# conditions for run-to-run reproducibility are a fixed thread count (the caller's
# torch.set_num_threads), MKL_DYNAMIC=FALSE and a fixed code path (MKL_CBWR). Set before torch
# loads MKL; a user's own setting wins.
os.environ.setdefault("MKL_DYNAMIC", "FALSE")
os.environ.setdefault("MKL_CBWR", "AUTO")

from segmenter.config import SegmenterConfig, register  # noqa: E402
from segmenter.errors import (DataError, ModelFileError, SegmenterConfigError,  # noqa: E402
                              SegmenterError)

# The rest is imported on first use (PEP 562): ``import segmenter.config`` (what every ``study``
# verb does to register its schemas) must not pay for torch and scikit-learn, about 2 s.
# ``evaluate`` is not among them: once the submodule segmenter.evaluate is imported, that name is
# the module.
_LAZY = {
    "Demonstration": "segmenter.data",
    "latency_table": "segmenter.evaluate", "latency_from_timings": "segmenter.evaluate",
    "Segmenter": "segmenter.model", "load_model": "segmenter.model_file",
    "save_model": "segmenter.model_file", "OnlineSegmenter": "segmenter.online",
    "Timings": "segmenter.online",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'segmenter' has no attribute {name!r}")


__all__ = ["SegmenterConfig", "register", "Demonstration", "DataError", "ModelFileError",
           "SegmenterConfigError", "SegmenterError", "latency_table",
           "latency_from_timings", "Segmenter", "load_model", "save_model", "OnlineSegmenter",
           "Timings"]
