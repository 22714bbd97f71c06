"""The online transition segmenter of the seed paper (Yamada et al.): hierarchical transition
state clustering on ResNet18 + autoencoder visual features and kinematic features, its baselines,
online prediction with per-module timings, model files, metrics and the evaluation protocol.

Works on arrays (:class:`segmenter.data.Demonstration`) and the vocabulary's segment names; never
imports ``study``. Entry points::

    from segmenter import Segmenter, SegmenterConfig, Demonstration
    model = Segmenter(SegmenterConfig(), method="hierarchical").fit(train_demos, segment_names)
    online = model.online()            # reset(); step(frame, kinematics, t)
    save_model(model, "models/x.pt"); load_model("models/x.pt", expected=config)
    evaluate(demos, segment_names, config)   # Table I; latency_table(model, demos) Table II
"""
from segmenter.config import SegmenterConfig, register
from segmenter.data import Demonstration
from segmenter.errors import DataError, ModelFileError, SegmenterConfigError, SegmenterError
from segmenter.evaluate import evaluate, latency_table, latency_from_timings
from segmenter.model import Segmenter
from segmenter.model_file import load_model, save_model
from segmenter.online import OnlineSegmenter, Timings

__all__ = ["SegmenterConfig", "register", "Demonstration", "DataError", "ModelFileError",
           "SegmenterConfigError", "SegmenterError", "evaluate", "latency_table",
           "latency_from_timings", "Segmenter", "load_model", "save_model", "OnlineSegmenter",
           "Timings"]
