"""Crash soak: SIGKILLs at random moments of real sessions, imports and NASA-TLX entries, each
followed by its recovery (``resume=true``, the import again, the entry again) and ``study
verify``: ``python -m study.bench.crash_soak --kills 100``.

Every kill is a real ``SIGKILL`` of a real ``study`` process at a moment drawn uniformly over how
long that command takes uninterrupted (measured first). What is counted after each recovery:

- **thrown away**: a trial whose file was in place when the process died that is not recorded as a
  final (success or failed) trial after the resume (recorded as aborted and run again, or not at
  all);
- **lost**: a row committed before the kill (trials, NASA-TLX forms, imported rows) that is gone
  or changed after the recovery;
- **duplicated**: a planned trial with more than one final row, a block with more than one form of
  an entry, an import recorded twice;
- **verify failed**: ``study verify`` exiting non-zero after the recovery.

The figures go to ``OUT/summary.json`` and one row per kill to ``OUT/kills.csv``; the dated
record is in ``docs/experiments/``. Sessions: the 4-trial session of a synthetic participant
(``protocol=validity``, two blocks of two trials, a NASA-TLX form after each, frames off).
Imports: the tidy tables and trial files of a finished study, imported into a new study.
NASA-TLX entries: paper forms typed in (``study tlx ... file= entry=1|2``) for a person's blocks.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

BLOCKS = ("protocol.blocks=[{phase:test,condition:unassisted,trials:2,tlx:true},"
          "{phase:test,condition:placebo,trials:2,tlx:true}]")
SESSION = ("protocol=validity", "apparatus.frames.enabled=false", BLOCKS)


@dataclass
class Kill:
    """One kill and what its recovery showed."""

    n: int
    kind: str             # session | import | tlx
    target: str           # participant, study or block
    delay_s: float        # when the kill came, after the process started
    killed: bool          # False: the command ended before the kill
    thrown_away: int = 0
    lost: int = 0
    duplicated: int = 0
    recovery_rc: int = 0
    verify_rc: int = 0
    note: str = ""


def _study(cwd: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.pop("STUDY_KILL_AT", None)
    return subprocess.run([sys.executable, "-m", "study.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _killed_at(cwd: Path, args: list[str], delay_s: float) -> bool:
    """Start ``study ARGS``, SIGKILL it after ``delay_s``; whether it was still running."""
    proc = subprocess.Popen([sys.executable, "-m", "study.cli", *args], cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        proc.wait(timeout=delay_s)
        return False
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        return True


def _timed(cwd: Path, *args: str) -> float:
    t0 = time.perf_counter()
    r = _study(cwd, *args)
    if r.returncode != 0:
        raise SystemExit(f"crash_soak: 'study {' '.join(args)}' failed: {r.stderr.strip()}")
    return time.perf_counter() - t0


def _rows(db: Path, sql: str) -> dict:
    if not db.exists():
        return {}
    conn = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    conn.row_factory = sqlite3.Row
    try:
        return {r["id"]: dict(r) for r in conn.execute(sql)}
    except sqlite3.Error:
        return {}
    finally:
        conn.close()


def _lost(before: dict, after: dict, mutable: tuple[str, ...] = ()) -> int:
    """Rows of ``before`` gone or changed in ``after`` (``mutable`` columns may change)."""
    n = 0
    for rid, row in before.items():
        now = after.get(rid)
        if now is None or any(now[k] != v for k, v in row.items() if k not in mutable):
            n += 1
    return n


# -- sessions ----------------------------------------------------------------------------------
def _trial_state(folder: Path) -> tuple[set[str], dict]:
    files = {p.relative_to(folder).as_posix() for p in (folder / "trials").rglob("*.trial.zip")} \
        if (folder / "trials").is_dir() else set()
    return files, _rows(folder / "study.sqlite", "SELECT * FROM trials")


def session_kill(work: Path, n: int, participant: str, delay_s: float) -> Kill:
    folder = work / "studies" / "soak"
    args = ["run", "study=soak", f"participant={participant}", *SESSION]
    started = (folder / "study.sqlite").exists() and bool(_rows(
        folder / "study.sqlite", f"SELECT p.id FROM participants p WHERE p.code = "
                                 f"'{participant}'"))
    killed = _killed_at(work, args + (["resume=true"] if started else []), delay_s)
    k = Kill(n, "session", participant, delay_s, killed)
    files, rows = _trial_state(folder)
    forms = _rows(folder / "study.sqlite", "SELECT * FROM tlx_forms")
    r = _study(work, *args, "resume=true") if killed else None
    if r is not None and r.returncode != 0 and "has already finished" not in r.stderr:
        k.recovery_rc, k.note = r.returncode, r.stderr.strip()[-300:]
    if r is not None and "never enrolled" in r.stderr:   # died before its enrolment was stored
        r = _study(work, *args)
        k.recovery_rc = r.returncode
    _, rows_after = _trial_state(folder)
    named = {row["trial_file"]: row["outcome"] for row in rows_after.values()
             if row["trial_file"]}
    k.thrown_away = sum(1 for f in files if named.get(f) not in ("success", "failed"))
    k.lost = _lost(rows, rows_after) + _lost(forms, _rows(folder / "study.sqlite",
                                                          "SELECT * FROM tlx_forms"))
    finals = [(row["session_id"], row["block"], row["trial"]) for row in rows_after.values()
              if row["outcome"] != "aborted"]
    k.duplicated = len(finals) - len(set(finals))
    k.verify_rc = _study(work, "verify", "study=soak").returncode
    return k


# -- imports -----------------------------------------------------------------------------------
def import_args(source: Path, root: str) -> list[str]:
    """``study import`` of the finished study ``source`` into the same study name under the
    storage root ``root`` (rows keep their study's name)."""
    export = source / "export"
    return ["import", f"study={source.name}", f"storage.root={root}",
            f"trials={export / 'trials.csv'}",
            f"tlx={export / 'tlx.csv'}", f"participants={export / 'participants.csv'}",
            f"trial_files={source}", "protocol=validity", BLOCKS]


def import_kill(work: Path, n: int, source: Path, delay_s: float) -> Kill:
    root = f"imports/{n:03d}"
    db = work / root / source.name / "study.sqlite"
    killed = _killed_at(work, import_args(source, root), delay_s)
    k = Kill(n, "import", root, delay_s, killed)
    before = _rows(db, "SELECT * FROM imported_rows")
    if killed:
        r = _study(work, *import_args(source, root))
        if r.returncode != 0 and not before:
            k.recovery_rc, k.note = r.returncode, r.stderr.strip()[-300:]
    after = _rows(db, "SELECT * FROM imported_rows")
    k.lost = _lost(before, after)
    imports = _rows(db, "SELECT * FROM imports")
    k.duplicated = max(0, len(imports) - 1)
    # the clean import of the same export (imports/000) holds what every import must hold
    want = _rows(work / "imports" / "000" / source.name / "study.sqlite",
                 "SELECT id, table_name, row_number, row_json FROM imported_rows")
    got = _rows(db, "SELECT id, table_name, row_number, row_json FROM imported_rows")
    key = lambda rows: sorted((r["table_name"], r["row_number"], r["row_json"])  # noqa: E731
                              for r in rows.values())
    if key(got) != key(want):
        k.lost += len(set(key(want)) - set(key(got))) or 1
    k.verify_rc = _study(work, "verify", f"study={source.name}",
                         f"storage.root={root}").returncode
    return k


# -- NASA-TLX entries --------------------------------------------------------------------------
def person_study(work: Path, n_blocks: int) -> None:
    """Study ``paper``: a person (Q01) with ``n_blocks`` one-trial blocks that each take a form,
    the trials simulated and committed as ``study run`` commits them, no form entered."""
    from dataclasses import replace

    from study.config import compose, to_object
    from study.protocol import make_plan, plan_rng
    from study.session.runner import _commit, synthetic_skill
    from study.session.trials import SimulatedTrials, trial_to_play
    from study.storage import StudyStore

    blocks = ",".join("{phase:test,condition:unassisted,trials:1,tlx:true}"
                      for _ in range(n_blocks))
    cfg = to_object(compose("run", ["study=paper", "participant=Q01", "protocol=validity",
                                    "apparatus.frames.enabled=false",
                                    f"protocol.blocks=[{blocks}]",
                                    f"storage.root={work / 'studies'}"]), "run")
    meta = {f.name: f.allowed[0] for f in cfg.protocol.participant_fields}
    with StudyStore.open(work / "studies", "paper") as store:
        p = store.enroll_participant("Q01", synthetic=False, metadata=meta,
                                     fields=cfg.protocol.participant_fields,
                                     consent="command_line", participant_index=0)
        plan = make_plan(cfg.protocol, p.index, plan_rng(0, p.index), participant="Q01",
                         study_seed=0)
        session = store.start_session("Q01", plan, config={"crash_soak": True})
        player = SimulatedTrials(cfg.apparatus, replace(
            cfg.operator, skill=3.0 * synthetic_skill(0, 0, 0.2)))
        try:
            while (spec := store.begin_trial(session.id)) is not None:
                record, _ = player.play(trial_to_play(spec, "Q01", cfg.assistance, None))
                _commit(store, spec, record.outcome, record, 2.0)
        finally:
            player.close()
        store.checkpoint()


def _sheet(path: Path, block: int, rng: random.Random) -> None:
    from study.tlx.scales import KEYS

    pairs = [(a, b) for i, a in enumerate(KEYS) for b in KEYS[i + 1:]]
    lines = ["format: nasa-tlx-paper/1", "participant: Q01", f"block: {block}", "ratings:"]
    lines += [f"  {k}: {5 * rng.randint(0, 20)}" for k in KEYS]
    lines += ["picks:"] + [f"  - [{a}, {b}, {rng.choice((a, b))}]" for a, b in pairs]
    path.write_text("\n".join(lines) + "\n")


def tlx_kill(work: Path, n: int, block: int, delay_s: float, rng: random.Random) -> Kill:
    db = work / "studies" / "paper" / "study.sqlite"
    sheet = work / f"sheet-{block}.yaml"
    _sheet(sheet, block, rng)
    base = ["tlx", "study=paper", "participant=Q01", f"block={block}", f"file={sheet}"]
    entry = rng.choice((1, 2))
    killed = _killed_at(work, base + [f"entry={entry}", "entered_by=AB"], delay_s)
    k = Kill(n, "tlx", f"block {block} entry {entry}", delay_s, killed)
    before = _rows(db, "SELECT * FROM tlx_forms")
    for e in (1, 2):   # the entry again (refused when it was stored), then the other one
        have = any(r["block"] == block and r["entry"] == e for r in
                   _rows(db, "SELECT * FROM tlx_forms").values())
        if not have:
            r = _study(work, *base, f"entry={e}", f"entered_by={'AB' if e == 1 else 'CD'}")
            if r.returncode != 0:
                k.recovery_rc, k.note = r.returncode, r.stderr.strip()[-300:]
    after = _rows(db, "SELECT * FROM tlx_forms")
    k.lost = _lost(before, after, mutable=("status",))
    keys = [(r["block"], r["entry"]) for r in after.values()]
    k.duplicated = len(keys) - len(set(keys))
    confirmed = [r for r in after.values() if r["block"] == block and r["status"] == "confirmed"]
    if len(confirmed) != 2:
        k.lost += 1
        k.note = k.note or f"block {block}: {len(confirmed)} confirmed entries"
    k.verify_rc = _study(work, "verify", "study=paper").returncode
    return k


# -- the soak ----------------------------------------------------------------------------------
def soak(kills: int, seed: int, work: Path, mix: dict[str, float], say=print) -> list[Kill]:
    rng = random.Random(seed)
    say("measuring each command uninterrupted ...")
    d_session = _timed(work, "run", "study=soak", "participant=P01", *SESSION)
    source = work / "studies" / "soak"
    _timed(work, "export", "study=soak")
    d_import = _timed(work, *import_args(source, "imports/000"))
    n_blocks = max(1, int(kills * mix.get("tlx", 0)) + 2)
    person_study(work, n_blocks)
    sheet = work / "sheet-0.yaml"
    _sheet(sheet, n_blocks, rng)
    d_tlx = _timed(work, "tlx", "study=paper", "participant=Q01", f"block={n_blocks}",
                   f"file={sheet}", "entry=1", "entered_by=AB")
    say(f"  session {d_session:.1f} s, import {d_import:.1f} s, NASA-TLX entry {d_tlx:.1f} s")
    out: list[Kill] = []
    participant, block, n = 2, 1, 0
    kinds = list(mix)
    t0 = time.perf_counter()
    while sum(k.killed for k in out) < kills:
        n += 1
        kind = rng.choices(kinds, weights=[mix[k] for k in kinds])[0]
        if kind == "tlx" and block >= n_blocks:
            kind = "session"
        if kind == "session":
            k = session_kill(work, n, f"P{participant:02d}", rng.uniform(0.0, d_session))
            if _session_done(work, f"P{participant:02d}"):
                participant += 1
        elif kind == "import":
            k = import_kill(work, n, source, rng.uniform(0.0, d_import))
        else:
            k = tlx_kill(work, n, block, rng.uniform(0.0, d_tlx), rng)
            block += 1
        out.append(k)
        done = sum(x.killed for x in out)
        bad = k.thrown_away + k.lost + k.duplicated + (k.verify_rc != 0) + (k.recovery_rc != 0)
        say(f"[{done}/{kills}] {k.kind} {k.target}: "
            f"{'killed' if k.killed else 'ended first'} at {k.delay_s:.2f} s; "
            f"{'ok' if not bad else 'PROBLEM ' + json.dumps(asdict(k))}; "
            f"elapsed {time.perf_counter() - t0:.0f} s")
    return out


def _session_done(work: Path, participant: str) -> bool:
    rows = _rows(work / "studies" / "soak" / "study.sqlite",
                 "SELECT s.id, s.status FROM sessions s JOIN participants p ON p.id = "
                 f"s.participant_id WHERE p.code = '{participant}'")
    return any(r["status"] == "completed" for r in rows.values())


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=100, help="SIGKILLs to deliver (default 100)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sessions", type=float, default=0.6, help="share of kills in sessions")
    ap.add_argument("--imports", type=float, default=0.2, help="share of kills in imports")
    ap.add_argument("--tlx", type=float, default=0.2, help="share in NASA-TLX entries")
    ap.add_argument("--out", type=Path, default=None, help="folder for kills.csv, summary.json")
    a = ap.parse_args(argv)
    if a.kills < 1:
        ap.error(f"--kills={a.kills} must be >= 1")
    mix = {"session": a.sessions, "import": a.imports, "tlx": a.tlx}
    with tempfile.TemporaryDirectory(prefix="crash-soak-") as tmp:
        work = Path(tmp)
        t0 = time.perf_counter()
        kills = soak(a.kills, a.seed, work, mix)
        wall = time.perf_counter() - t0
    real = [k for k in kills if k.killed]
    summary = {
        "kills": len(real), "commands_that_ended_first": len(kills) - len(real),
        "by_kind": {kind: sum(k.kind == kind for k in real) for kind in mix},
        "thrown_away": sum(k.thrown_away for k in kills),
        "lost": sum(k.lost for k in kills), "duplicated": sum(k.duplicated for k in kills),
        "recovery_failed": sum(k.recovery_rc != 0 for k in kills),
        "verify_failed": sum(k.verify_rc != 0 for k in kills),
        "seed": a.seed, "wall_s": round(wall, 1),
    }
    print(json.dumps(summary, indent=1))
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        with open(a.out / "kills.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(asdict(kills[0])))
            w.writeheader()
            w.writerows(asdict(k) for k in kills)
        (a.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    bad = summary["thrown_away"] + summary["lost"] + summary["duplicated"] + \
        summary["verify_failed"] + summary["recovery_failed"]
    raise SystemExit(1 if bad else 0)


if __name__ == "__main__":
    main()
