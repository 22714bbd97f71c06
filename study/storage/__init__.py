"""The study's records: an embedded SQLite database per study behind one facade,
:class:`StudyStore` (:mod:`.store`), composed of modules of one job each (:mod:`.database`,
:mod:`.records`, :mod:`.lifecycle`, :mod:`.tlx_entry`, :mod:`.corrections`, :mod:`.imports`,
:mod:`.tables`, :mod:`.status`); its schema and migrations (:mod:`.schema`), and the storage
config (:mod:`.config`)."""
from study.storage.config import StorageConfig, check_study_name
from study.storage.schema import LATEST_VERSION
from study.storage.store import (DB_NAME, Participant, Session, StorageError, StudyStatus,
                                 StudyStore, TlxResult, TrialInProgressError, StartedTrial, now_iso)

__all__ = ["StorageConfig", "check_study_name", "LATEST_VERSION", "DB_NAME", "Participant",
           "Session", "StorageError", "StudyStatus", "StudyStore", "TlxResult",
           "TrialInProgressError", "StartedTrial", "now_iso"]
