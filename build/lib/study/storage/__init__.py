"""The study's records: an embedded SQLite database per study (:mod:`.store`), its schema and
migrations (:mod:`.schema`), and the storage config (:mod:`.config`)."""
from study.storage.config import StorageConfig, check_study_name
from study.storage.schema import LATEST_VERSION
from study.storage.store import (DB_NAME, Participant, Session, StorageError, StudyStatus,
                                 StudyStore, TlxResult, TrialInProgressError, TrialSpec, now_iso)

__all__ = ["StorageConfig", "check_study_name", "LATEST_VERSION", "DB_NAME", "Participant",
           "Session", "StorageError", "StudyStatus", "StudyStore", "TlxResult",
           "TrialInProgressError", "TrialSpec", "now_iso"]
