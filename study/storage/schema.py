"""The study database's schema and its ordered migrations.

``schema_version`` holds one row per applied migration; the highest is the database's version
(mirrored in ``PRAGMA user_version``). Opening a database applies the missing migrations in order,
inside one ``BEGIN IMMEDIATE`` transaction; a database from a newer schema than this harness knows
is refused untouched. ``PRAGMA application_id`` marks the file as a study database.

Every change to a record table is logged by triggers into ``audit_log`` (append-only: triggers
refuse UPDATE and DELETE on it): an insert as one row holding the new row as JSON, an update as one
row per changed column with the old and new value. Who made the change and why come from
``audit_context``, a one-row table the store fills at the start of each write transaction (writes
are serialised, so it is never shared) and empties before commit. Record rows are never deleted
(triggers refuse), and the columns that identify a record, or point at its trial file, can never be
updated.
"""
from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from typing import Callable, Sequence

from contracts.outcomes import OUTCOMES
from contracts.tlx_form import DEFAULT_FORM, FORM_IDS
from study.protocol.schema import CONDITIONS, PHASES
from study.tlx.scales import KEYS as TLX_KEYS

#: "STDY" in ASCII: marks a file as a study database (PRAGMA application_id).
APPLICATION_ID = 0x53544459


def _in(values: Sequence[str]) -> str:
    return "(" + ", ".join(f"'{v}'" for v in values) + ")"


_RATING_CHECKS = ",\n  ".join(
    f"{k} INTEGER NOT NULL CHECK (typeof({k}) = 'integer' AND {k} BETWEEN 0 AND 100 "
    f"AND {k} % 5 = 0)" for k in TLX_KEYS)
_WEIGHT_CHECKS = ",\n  ".join(
    f"w_{k} INTEGER NOT NULL CHECK (typeof(w_{k}) = 'integer' AND w_{k} BETWEEN 0 AND 5)"
    for k in TLX_KEYS)
_WEIGHT_SUM = " + ".join(f"w_{k}" for k in TLX_KEYS)
_WWL = " + ".join(f"w_{k} * {k}" for k in TLX_KEYS)
_RAW = " + ".join(TLX_KEYS)

V1_TABLES = f"""
CREATE TABLE schema_version (
  version INTEGER PRIMARY KEY CHECK (version >= 1),
  applied_at TEXT NOT NULL,
  description TEXT NOT NULL
);
CREATE TABLE study (
  id INTEGER PRIMARY KEY CHECK (id = 1),
  name TEXT NOT NULL CHECK (length(name) BETWEEN 1 AND 64),
  created_at TEXT NOT NULL,
  code_version TEXT NOT NULL
);
CREATE TABLE audit_context (
  id INTEGER PRIMARY KEY CHECK (id = 1),
  change_id TEXT NOT NULL,
  actor TEXT NOT NULL,
  reason TEXT NOT NULL
);
CREATE TABLE audit_log (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  at TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ', 'now')),
  table_name TEXT NOT NULL,
  row_id INTEGER NOT NULL,
  action TEXT NOT NULL CHECK (action IN ('insert', 'update')),
  field TEXT,
  old_value,  -- no declared type: values kept exactly as they were
  new_value,
  actor TEXT NOT NULL,
  reason TEXT NOT NULL,
  change_id TEXT NOT NULL
);
CREATE TABLE participants (
  id INTEGER PRIMARY KEY,
  code TEXT NOT NULL UNIQUE CHECK (length(code) BETWEEN 1 AND 32 AND code GLOB '[A-Za-z]*'
                                   AND NOT code GLOB '*[^A-Za-z0-9_-]*'),
  participant_index INTEGER NOT NULL UNIQUE CHECK (participant_index >= 0),
  synthetic INTEGER NOT NULL CHECK (synthetic IN (0, 1)),
  metadata_json TEXT NOT NULL CHECK (json_valid(metadata_json)
                                     AND json_type(metadata_json) = 'object'),
  fields_json TEXT NOT NULL CHECK (json_valid(fields_json) AND json_type(fields_json) = 'array'),
  consent_method TEXT NOT NULL CHECK (consent_method IN ('prompt', 'command_line',
                                                         'not_applicable_synthetic')),
  consent_confirmed_at TEXT,
  enrolled_at TEXT NOT NULL,
  CHECK ((synthetic = 1) = (consent_method = 'not_applicable_synthetic')),
  CHECK (synthetic = 1 OR consent_confirmed_at IS NOT NULL)
);
CREATE TABLE sessions (
  id INTEGER PRIMARY KEY,
  participant_id INTEGER NOT NULL REFERENCES participants(id),
  number INTEGER NOT NULL CHECK (number >= 1),
  protocol TEXT NOT NULL,
  study_seed INTEGER,
  config_json TEXT NOT NULL CHECK (json_valid(config_json)),
  plan_json TEXT NOT NULL CHECK (json_valid(plan_json)),
  code_version TEXT NOT NULL,
  started_at TEXT NOT NULL,
  ended_at TEXT,
  status TEXT NOT NULL CHECK (status IN ('running', 'completed', 'abandoned')),
  status_reason TEXT,
  UNIQUE (participant_id, number),
  CHECK ((status = 'running') = (ended_at IS NULL))
);
CREATE TABLE blocks (
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  block INTEGER NOT NULL CHECK (block >= 1),
  phase TEXT NOT NULL CHECK (phase IN {_in(PHASES)}),
  condition TEXT NOT NULL CHECK (condition IN {_in(CONDITIONS)}),
  n_trials INTEGER NOT NULL CHECK (n_trials >= 1),
  tlx INTEGER NOT NULL CHECK (tlx IN (0, 1)),
  rest_after_s REAL NOT NULL CHECK (rest_after_s >= 0),
  UNIQUE (session_id, block)
);
CREATE TABLE trial_starts (
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  block_id INTEGER NOT NULL REFERENCES blocks(id),
  trial INTEGER NOT NULL CHECK (trial >= 1),
  attempt INTEGER NOT NULL CHECK (attempt >= 1),
  started_at TEXT NOT NULL,
  host TEXT,
  pid INTEGER,
  UNIQUE (block_id, trial, attempt)
);
CREATE TABLE trials (
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  block_id INTEGER NOT NULL REFERENCES blocks(id),
  start_id INTEGER NOT NULL UNIQUE REFERENCES trial_starts(id),
  block INTEGER NOT NULL CHECK (block >= 1),
  trial INTEGER NOT NULL CHECK (trial >= 1),
  seq INTEGER NOT NULL CHECK (seq >= 1),
  attempt INTEGER NOT NULL CHECK (attempt >= 1),
  phase TEXT NOT NULL CHECK (phase IN {_in(PHASES)}),
  condition TEXT NOT NULL CHECK (condition IN {_in(CONDITIONS)}),
  peg_from INTEGER NOT NULL CHECK (peg_from >= 0),
  peg_to INTEGER NOT NULL CHECK (peg_to >= 0),
  seed INTEGER NOT NULL CHECK (seed >= 0),
  started_at TEXT NOT NULL,
  ended_at TEXT NOT NULL,
  completion_time_s REAL CHECK (completion_time_s IS NULL OR completion_time_s >= 0),
  outcome TEXT NOT NULL CHECK (outcome IN {_in(OUTCOMES)}),
  reason TEXT NOT NULL CHECK (length(reason) > 0),
  trial_file TEXT UNIQUE CHECK (trial_file IS NULL OR (substr(trial_file, 1, 1) <> '/'
                                                       AND trial_file NOT LIKE '%..%')),
  file_sha256 TEXT CHECK (file_sha256 IS NULL OR (length(file_sha256) = 64
                                                  AND NOT file_sha256 GLOB '*[^0-9a-f]*')),
  metrics_json TEXT NOT NULL CHECK (json_valid(metrics_json)
                                    AND json_type(metrics_json) = 'object'),
  committed_at TEXT NOT NULL,
  UNIQUE (session_id, block, trial, attempt),
  CHECK ((trial_file IS NULL) = (file_sha256 IS NULL)),
  CHECK (outcome = 'aborted' OR trial_file IS NOT NULL),
  CHECK (outcome <> 'success' OR (reason = 'completed' AND completion_time_s IS NOT NULL))
);
CREATE TABLE tlx_forms (
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  block_id INTEGER NOT NULL REFERENCES blocks(id),
  block INTEGER NOT NULL CHECK (block >= 1),
  entry INTEGER NOT NULL CHECK (entry IN (1, 2)),
  {_RATING_CHECKS},
  picks_json TEXT NOT NULL CHECK (json_valid(picks_json) AND json_array_length(picks_json) = 15),
  {_WEIGHT_CHECKS},
  wwl REAL NOT NULL,
  raw_tlx REAL NOT NULL,
  entered_by TEXT NOT NULL CHECK (length(entered_by) > 0),
  entered_at TEXT NOT NULL,
  source TEXT NOT NULL CHECK (source IN ('cli', 'file', 'model')),
  model_output INTEGER NOT NULL CHECK (model_output IN (0, 1)),
  model_json TEXT CHECK (model_json IS NULL OR json_valid(model_json)),
  source_file TEXT,
  source_sha256 TEXT,
  status TEXT NOT NULL CHECK (status IN ('confirmed', 'pending', 'mismatch')),
  UNIQUE (block_id, entry),
  CHECK ({_WEIGHT_SUM} = 15),
  CHECK (abs(wwl - ({_WWL}) / 15.0) < 1e-9),
  CHECK (abs(raw_tlx - ({_RAW}) / 6.0) < 1e-9),
  CHECK (model_output = (source = 'model')),
  CHECK (source = 'model' OR model_json IS NULL),
  CHECK (source <> 'model' OR model_json IS NOT NULL),
  CHECK (source = 'file' OR (entry = 1 AND status = 'confirmed'))
);
CREATE INDEX trials_by_block ON trials (block_id, trial, attempt);
CREATE INDEX starts_by_session ON trial_starts (session_id);
CREATE INDEX tlx_by_session ON tlx_forms (session_id, block);
CREATE INDEX audit_by_row ON audit_log (table_name, row_id);
CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log
BEGIN SELECT RAISE(ABORT, 'audit_log is append-only: rows are never updated'); END;
CREATE TRIGGER audit_log_no_delete BEFORE DELETE ON audit_log
BEGIN SELECT RAISE(ABORT, 'audit_log is append-only: rows are never deleted'); END;
CREATE TRIGGER schema_version_no_update BEFORE UPDATE ON schema_version
BEGIN SELECT RAISE(ABORT, 'schema_version rows are never changed'); END;
CREATE TRIGGER schema_version_no_delete BEFORE DELETE ON schema_version
BEGIN SELECT RAISE(ABORT, 'schema_version rows are never deleted'); END;
CREATE TRIGGER trials_match_block BEFORE INSERT ON trials
WHEN NOT EXISTS (SELECT 1 FROM blocks b WHERE b.id = NEW.block_id
                 AND b.session_id = NEW.session_id AND b.block = NEW.block
                 AND b.phase = NEW.phase AND b.condition = NEW.condition
                 AND NEW.trial <= b.n_trials)
  OR NOT EXISTS (SELECT 1 FROM trial_starts s WHERE s.id = NEW.start_id
                 AND s.block_id = NEW.block_id AND s.trial = NEW.trial
                 AND s.attempt = NEW.attempt)
BEGIN SELECT RAISE(ABORT, 'trial row does not match its block or its start record'); END;
CREATE TRIGGER tlx_match_block BEFORE INSERT ON tlx_forms
WHEN NOT EXISTS (SELECT 1 FROM blocks b WHERE b.id = NEW.block_id
                 AND b.session_id = NEW.session_id AND b.block = NEW.block AND b.tlx = 1)
BEGIN SELECT RAISE(ABORT, 'TLX form does not match a block that takes one'); END;
"""

#: Columns that identify a record or point at data; never updated.
IMMUTABLE: dict[str, tuple[str, ...]] = {
    "study": ("id", "name", "created_at", "code_version"),
    "participants": ("id", "code", "participant_index", "synthetic", "fields_json",
                     "consent_method", "consent_confirmed_at", "enrolled_at"),
    "sessions": ("id", "participant_id", "number", "protocol", "study_seed", "config_json",
                 "plan_json", "code_version", "started_at"),
    "blocks": ("id", "session_id", "block", "phase", "condition", "n_trials", "tlx",
               "rest_after_s"),
    "trial_starts": ("id", "session_id", "block_id", "trial", "attempt", "started_at", "host",
                     "pid"),
    "trials": ("id", "session_id", "block_id", "start_id", "block", "trial", "seq", "attempt",
               "phase", "condition", "peg_from", "peg_to", "seed", "started_at", "ended_at",
               "completion_time_s", "trial_file", "file_sha256", "metrics_json", "committed_at"),
    "tlx_forms": ("id", "session_id", "block_id", "block", "entry", "entered_by", "entered_at",
                  "source", "model_output", "model_json", "source_file", "source_sha256"),
}
#: Tables of the first schema version (their audit triggers are created by migration 1).
V1_AUDITED = ("study", "participants", "sessions", "blocks", "trial_starts", "trials",
              "tlx_forms")

#: Migration 2: records gathered outside the harness (``study import``). An import is one row of
#: ``imports`` (sources with their SHA-256, who, when, each table's column order) and one
#: ``imported_rows`` row per table row, holding the validated row as a JSON object so every column
#: a lab's table carries survives unchanged. A study holds either harness records or one import,
#: never both (the store refuses to mix them).
V2_TABLES = """
CREATE TABLE imports (
  id INTEGER PRIMARY KEY,
  imported_at TEXT NOT NULL,
  actor TEXT NOT NULL CHECK (length(actor) > 0),
  code_version TEXT NOT NULL,
  sources_json TEXT NOT NULL CHECK (json_valid(sources_json)
                                    AND json_type(sources_json) = 'object'),
  columns_json TEXT NOT NULL CHECK (json_valid(columns_json)
                                    AND json_type(columns_json) = 'object')
);
CREATE TABLE imported_rows (
  id INTEGER PRIMARY KEY,
  import_id INTEGER NOT NULL REFERENCES imports(id),
  table_name TEXT NOT NULL CHECK (table_name IN ('trials', 'tlx', 'participants')),
  row_number INTEGER NOT NULL CHECK (row_number >= 1),
  row_json TEXT NOT NULL CHECK (json_valid(row_json) AND json_type(row_json) = 'object'),
  UNIQUE (import_id, table_name, row_number)
);
CREATE INDEX imported_rows_by_table ON imported_rows (table_name, import_id, row_number);
"""
IMMUTABLE["imports"] = ("id", "imported_at", "actor", "code_version", "sources_json",
                        "columns_json")
IMMUTABLE["imported_rows"] = ("id", "import_id", "table_name", "row_number", "row_json")

#: Migration 3: NASA-TLX forms of the form the protocol declares (``contracts.tlx_form``). The
#: ``tlx_forms`` table is rebuilt with a ``tlx_form`` column (every row stored before holds the
#: default form, ``weighted-step5-scales``) and CHECKs that follow it: ratings on the form's grid
#: (steps of 5 or 1 as integers, or any number 0-100), the 15 picks and the weights exactly when
#: weighted per scale, the WWL exactly when weighted, the raw TLX when raw or per scale, and no
#: ratings for a score-only form. Rows keep their ids (the audit log refers to them); the copy is
#: not an insert of new records, so it is not logged again.
_FORM_IN = _in(FORM_IDS)
_V3_RATINGS = ",\n  ".join(
    f"{k} INTEGER CHECK ({k} IS NULL OR (typeof({k}) IN ('integer', 'real') "
    f"AND {k} BETWEEN 0 AND 100))" for k in TLX_KEYS)
_V3_WEIGHTS = ",\n  ".join(
    f"w_{k} INTEGER CHECK (w_{k} IS NULL OR (typeof(w_{k}) = 'integer' AND w_{k} BETWEEN 0 "
    "AND 5))" for k in TLX_KEYS)
_ALL_RATINGS = " AND ".join(f"{k} IS NOT NULL" for k in TLX_KEYS)
_NO_RATINGS = " AND ".join(f"{k} IS NULL" for k in TLX_KEYS)
_ALL_WEIGHTS = " AND ".join(f"w_{k} IS NOT NULL" for k in TLX_KEYS)
_NO_WEIGHTS = " AND ".join(f"w_{k} IS NULL" for k in TLX_KEYS)
_STEP5 = " AND ".join(f"({k} IS NULL OR (typeof({k}) = 'integer' AND {k} % 5 = 0))"
                      for k in TLX_KEYS)
_STEP1 = " AND ".join(f"({k} IS NULL OR typeof({k}) = 'integer')" for k in TLX_KEYS)
V3_TLX_FORMS = f"""
CREATE TABLE tlx_forms_v3 (
  id INTEGER PRIMARY KEY,
  session_id INTEGER NOT NULL REFERENCES sessions(id),
  block_id INTEGER NOT NULL REFERENCES blocks(id),
  block INTEGER NOT NULL CHECK (block >= 1),
  entry INTEGER NOT NULL CHECK (entry IN (1, 2)),
  {_V3_RATINGS},
  picks_json TEXT CHECK (picks_json IS NULL OR (json_valid(picks_json)
                                                AND json_array_length(picks_json) = 15)),
  {_V3_WEIGHTS},
  wwl REAL CHECK (wwl IS NULL OR (typeof(wwl) = 'real' AND wwl BETWEEN 0 AND 100)),
  raw_tlx REAL CHECK (raw_tlx IS NULL OR (typeof(raw_tlx) = 'real'
                                          AND raw_tlx BETWEEN 0 AND 100)),
  entered_by TEXT NOT NULL CHECK (length(entered_by) > 0),
  entered_at TEXT NOT NULL,
  source TEXT NOT NULL CHECK (source IN ('cli', 'file', 'model')),
  model_output INTEGER NOT NULL CHECK (model_output IN (0, 1)),
  model_json TEXT CHECK (model_json IS NULL OR json_valid(model_json)),
  source_file TEXT,
  source_sha256 TEXT,
  status TEXT NOT NULL CHECK (status IN ('confirmed', 'pending', 'mismatch')),
  tlx_form TEXT NOT NULL DEFAULT '{DEFAULT_FORM.id}' CHECK (tlx_form IN {_FORM_IN}),
  UNIQUE (block_id, entry),
  CHECK (CASE WHEN tlx_form LIKE '%-scales' THEN {_ALL_RATINGS} ELSE {_NO_RATINGS} END),
  CHECK (tlx_form NOT LIKE '%-step5-%' OR ({_STEP5})),
  CHECK (tlx_form NOT LIKE '%-step1-%' OR ({_STEP1})),
  CHECK (CASE WHEN tlx_form LIKE 'weighted-%-scales'
              THEN picks_json IS NOT NULL AND {_ALL_WEIGHTS}
              ELSE picks_json IS NULL AND {_NO_WEIGHTS} END),
  CHECK (w_mental IS NULL OR {_WEIGHT_SUM} = 15),
  CHECK ((wwl IS NOT NULL) = (tlx_form LIKE 'weighted-%')),
  CHECK ((raw_tlx IS NOT NULL) = (tlx_form LIKE 'raw-%' OR tlx_form LIKE '%-scales')),
  CHECK (w_mental IS NULL OR abs(wwl - ({_WWL}) / 15.0) < 1e-9),
  CHECK (mental IS NULL OR abs(raw_tlx - ({_RAW}) / 6.0) < 1e-9),
  CHECK (model_output = (source = 'model')),
  CHECK (source = 'model' OR model_json IS NULL),
  CHECK (source <> 'model' OR model_json IS NOT NULL),
  CHECK (source = 'file' OR (entry = 1 AND status = 'confirmed'))
);
"""
V3_AFTER = """
CREATE INDEX tlx_by_session ON tlx_forms (session_id, block);
CREATE TRIGGER tlx_match_block BEFORE INSERT ON tlx_forms
WHEN NOT EXISTS (SELECT 1 FROM blocks b WHERE b.id = NEW.block_id
                 AND b.session_id = NEW.session_id AND b.block = NEW.block AND b.tlx = 1)
BEGIN SELECT RAISE(ABORT, 'TLX form does not match a block that takes one'); END;
"""
IMMUTABLE["tlx_forms"] = IMMUTABLE["tlx_forms"] + ("tlx_form",)
AUDITED = tuple(IMMUTABLE)


def _columns(conn: sqlite3.Connection, table: str) -> list[str]:
    return [r[1] for r in conn.execute(f"PRAGMA table_info({table})")]


def audit_triggers(conn: sqlite3.Connection, table: str) -> list[str]:
    """Triggers logging every insert and column update of ``table``, and refusing deletes and
    updates of its immutable columns."""
    cols = _columns(conn, table)
    ctx = ("COALESCE((SELECT actor FROM audit_context WHERE id = 1), 'unknown (no context)'), "
           "COALESCE((SELECT reason FROM audit_context WHERE id = 1), 'direct database change'), "
           "COALESCE((SELECT change_id FROM audit_context WHERE id = 1), 'none')")
    row_json = "json_object(" + ", ".join(f"'{c}', NEW.{c}" for c in cols) + ")"
    out = [
        f"CREATE TRIGGER audit_{table}_insert AFTER INSERT ON {table} BEGIN "
        f"INSERT INTO audit_log (table_name, row_id, action, field, old_value, new_value, actor, "
        f"reason, change_id) VALUES ('{table}', NEW.id, 'insert', NULL, NULL, {row_json}, {ctx}); "
        f"END",
        f"CREATE TRIGGER {table}_no_delete BEFORE DELETE ON {table} BEGIN "
        f"SELECT RAISE(ABORT, '{table} rows are never deleted: the study record is "
        f"append-only'); END",
    ]
    immutable = [c for c in IMMUTABLE[table] if c in cols]  # the table as this migration has it
    out.append(
        f"CREATE TRIGGER {table}_immutable BEFORE UPDATE OF {', '.join(immutable)} ON {table} "
        "WHEN " + " OR ".join(f"OLD.{c} IS NOT NEW.{c}" for c in immutable) + " BEGIN "
        f"SELECT RAISE(ABORT, '{table}: identifying and data columns are never changed'); END")
    for c in cols:
        if c in immutable:
            continue
        out.append(
            f"CREATE TRIGGER audit_{table}_{c} AFTER UPDATE OF {c} ON {table} "
            f"WHEN OLD.{c} IS NOT NEW.{c} BEGIN "
            f"INSERT INTO audit_log (table_name, row_id, action, field, old_value, new_value, "
            f"actor, reason, change_id) VALUES ('{table}', NEW.id, 'update', '{c}', OLD.{c}, "
            f"NEW.{c}, {ctx}); END")
    return out


def split_sql(script: str) -> list[str]:
    """Split a script into statements (trigger bodies kept whole), without executescript (which
    would commit the open transaction)."""
    out, buf = [], ""
    for line in script.splitlines(keepends=True):
        buf += line
        if sqlite3.complete_statement(buf):
            if buf.strip():
                out.append(buf.strip())
            buf = ""
    if buf.strip():
        raise ValueError(f"incomplete SQL statement: {buf.strip()[:60]}...")
    return out


def _v1(conn: sqlite3.Connection) -> None:
    for stmt in split_sql(V1_TABLES):
        conn.execute(stmt)
    for table in V1_AUDITED:
        for stmt in audit_triggers(conn, table):
            conn.execute(stmt)
    conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")


def _v2(conn: sqlite3.Connection) -> None:
    for stmt in split_sql(V2_TABLES):
        conn.execute(stmt)
    for table in ("imports", "imported_rows"):
        for stmt in audit_triggers(conn, table):
            conn.execute(stmt)


def _v3(conn: sqlite3.Connection) -> None:
    cols = ", ".join(_columns(conn, "tlx_forms"))
    conn.execute(V3_TLX_FORMS)
    conn.execute(f"INSERT INTO tlx_forms_v3 ({cols}) SELECT {cols} FROM tlx_forms ORDER BY id")
    conn.execute("DROP TABLE tlx_forms")  # with its triggers and index; no trigger fires
    conn.execute("ALTER TABLE tlx_forms_v3 RENAME TO tlx_forms")
    for stmt in split_sql(V3_AFTER):
        conn.execute(stmt)
    for stmt in audit_triggers(conn, "tlx_forms"):
        conn.execute(stmt)


V4_TABLES = """
CREATE TABLE session_owners (
  session_id INTEGER PRIMARY KEY REFERENCES sessions(id),
  token TEXT NOT NULL CHECK (length(token) = 32),
  host TEXT NOT NULL,
  pid INTEGER NOT NULL CHECK (pid >= 0),
  owner_since TEXT NOT NULL,
  heartbeat_at TEXT NOT NULL
);
"""


def _v4(conn: sqlite3.Connection) -> None:
    # not audited: the heartbeat changes every few seconds; a takeover is logged by hand
    for stmt in split_sql(V4_TABLES):
        conn.execute(stmt)


@dataclass(frozen=True)
class Migration:
    version: int
    description: str
    apply: Callable[[sqlite3.Connection], None]


#: Ordered migrations; a new schema version appends one (never edit an applied one).
MIGRATIONS: tuple[Migration, ...] = (
    Migration(1, "initial schema: participants, sessions, blocks, trials, NASA-TLX forms, "
                 "audit log", _v1),
    Migration(2, "imported records: imports, imported_rows (study import)", _v2),
    Migration(3, "NASA-TLX forms of the declared form: tlx_forms.tlx_form, checks by form", _v3),
    Migration(4, "the owner of each running session and its heartbeat: session_owners", _v4),
)
LATEST_VERSION = MIGRATIONS[-1].version
