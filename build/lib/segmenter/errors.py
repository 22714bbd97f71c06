"""Errors a user can cause with the segmenter: bad data, a bad config value, a bad model file.

Each message is one line naming the demonstration, key or file and what is allowed, so the ``study``
verbs can print it without a traceback. All are ``ValueError`` subclasses, so code that already
catches ``ValueError`` keeps working.
"""
from __future__ import annotations


class SegmenterError(ValueError):
    """Base class of the segmenter's user errors."""


class SegmenterConfigError(SegmenterError):
    """A configuration value that is not allowed (``segmenter.<key>=<value> is invalid: ...``)."""


class DataError(SegmenterError):
    """A demonstration the segmenter cannot use (wrong frame size, NaN kinematics, no frames...)."""


class ModelFileError(SegmenterError):
    """A file that is not a segmenter model, or one fit with another feature configuration."""


class NotFittedError(SegmenterError):
    """A model used before ``fit``."""
