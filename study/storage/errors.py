"""The errors the study store raises: a refused or impossible operation, one line saying why."""
from __future__ import annotations

from study.errors import UserError


class StorageError(UserError):
    """A refused or impossible storage operation; the message says what and why."""


class TrialInProgressError(StorageError):
    """A trial of the session was started and never recorded (a crash): resolve it first."""
