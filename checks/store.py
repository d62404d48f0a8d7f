"""The results store: one SQLite file (stdlib ``sqlite3``, WAL journal), no pickle.

Tables
------
``runs``: one row per ``theorem-check run`` (seed, budget, claim ids, trial counts as JSON,
package version, creation time). ``trials``: one row per (run, claim, trial) with the margin,
whether the statement held, the outcome as JSON, an error message if the trial raised, and its
seconds. The primary key (run, claim, trial) makes a trial impossible to store twice.

A run is recorded as the command's first write, before any claim is imported; each finished
trial is committed in its own transaction the moment it arrives. So a run killed at any point
(SIGINT or SIGKILL) loses no finished trial, and ``--resume`` continues the run that was
interrupted and runs exactly its missing trials. Several processes may write one store at once
(SQLite's locks; a new store is created under ``BEGIN IMMEDIATE``). A file that is not a store
(not SQLite, truncated or damaged, another application's database, a newer schema) raises
:class:`~theory.errors.StoreError` naming the path and what the file is; so does a write that
fails (a full disk), after which everything stored before is kept.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import sqlite3
import time
import urllib.parse

from theory.errors import StoreError

__all__ = ["ResultsStore"]

APPLICATION_ID = 0x54484B43  # "THKC"
SCHEMA_VERSION = 1
# seconds a writer waits for another process's lock on the store
_BUSY_TIMEOUT = 30

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id   INTEGER PRIMARY KEY AUTOINCREMENT,
    created  TEXT NOT NULL,
    version  TEXT NOT NULL,
    seed     INTEGER NOT NULL,
    budget   TEXT NOT NULL,
    plan     TEXT NOT NULL  -- JSON: {claim_id: n_trials}, in run order
);
CREATE TABLE IF NOT EXISTS trials (
    run_id   INTEGER NOT NULL REFERENCES runs(run_id),
    claim_id TEXT NOT NULL,
    trial    INTEGER NOT NULL,
    margin   REAL,
    held     INTEGER,
    outcome  TEXT,
    error    TEXT,
    seconds  REAL NOT NULL,
    PRIMARY KEY (run_id, claim_id, trial)
);
"""


_HEADER = b"SQLite format 3\x00"


class ResultsStore:
    """An open results store; use as a context manager or call :meth:`close`.

    ``readonly=True`` opens an existing store without writing to it (``report`` and ``show``),
    so a store on a read-only file or folder can still be read; ``create=False`` opens an
    existing store for writing (``run --resume``). A new store is created in place
    inside one ``BEGIN IMMEDIATE`` transaction: SQLite's lock makes a second process that
    creates the same store at the same moment wait and then find the schema, and a process
    killed mid-way leaves an uncommitted (empty) file that the next open creates again. Any
    file that is not a store (not SQLite, truncated, another application's database, a newer
    schema) raises :class:`~theory.errors.StoreError` naming the path and what the file is, in
    both modes, before anything is read or written.
    """

    def __init__(self, path, *, readonly=False, create=True):
        self.path = os.fspath(path)
        self.readonly = readonly
        parent = os.path.dirname(os.path.abspath(self.path))
        if not os.path.isdir(parent):
            raise StoreError(
                f"cannot create the results store {self.path}: the folder {parent} does not exist"
            )
        if os.path.isdir(self.path):
            raise StoreError(f"the results store {self.path} is a folder, not a file")
        size = os.path.getsize(self.path) if os.path.exists(self.path) else None
        existing_only = readonly or not create
        if existing_only and size is None:
            raise StoreError(f"no results store at {self.path}")
        if existing_only and size == 0:
            raise StoreError(f"{self.path} is an empty file, not a theorem-check results store")
        if size:
            self._check_header(size)
        self.conn = self._connect()
        try:
            if not existing_only:
                self._create_if_new()
            self._check_contents()
            if not readonly:
                self._prepare_for_writing()
        except sqlite3.DatabaseError as exc:
            self.conn.close()
            raise self._error(exc) from None
        except StoreError:
            self.conn.close()
            raise

    def _check_header(self, size):
        try:
            with open(self.path, "rb") as fh:
                header = fh.read(len(_HEADER))
        except OSError as exc:
            raise StoreError(f"cannot read the results store {self.path}: {exc}") from None
        if header != _HEADER or size < 512:
            what = "a file too short to be an SQLite database" if size < 512 else "not SQLite"
            raise StoreError(
                f"{self.path} is not a theorem-check results store ({what}, {size} bytes); "
                "pass another --store path"
            )

    def _error(self, exc):
        """The :class:`StoreError` for an SQLite error met while opening or reading."""
        if isinstance(exc, sqlite3.OperationalError):
            return StoreError(f"cannot read the results store {self.path}: {exc}")
        return StoreError(
            f"{self.path} is not a usable theorem-check results store ({exc}: truncated or "
            "damaged); pass another --store path"
        )

    def _unwritable(self, exc):
        """The :class:`StoreError` of a store that cannot be opened for writing."""
        return StoreError(
            f"cannot write to the results store {self.path}: {exc} (check the permissions of "
            "the file and of its folder, or pass another --store path)"
        )

    def _create_if_new(self):
        """Create the schema unless the database has one; a database with no table and no
        application id is new (SQLite creates the file empty, and a creation that did not
        commit leaves it so)."""
        conn = self.conn
        try:
            conn.execute("BEGIN IMMEDIATE")
        except sqlite3.OperationalError as exc:
            raise self._unwritable(exc) from None
        try:
            empty = conn.execute("SELECT count(*) FROM sqlite_master").fetchall()[0][0] == 0
            if empty and conn.execute("PRAGMA application_id").fetchall()[0][0] == 0:
                for statement in _SCHEMA.split(";"):
                    if statement.strip():
                        conn.execute(statement)
                conn.execute(f"PRAGMA application_id={APPLICATION_ID}")
                conn.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise

    def _check_contents(self):
        # fetchall: an unfinished statement would hold its read lock into the writes below
        app_id = self.conn.execute("PRAGMA application_id").fetchall()[0][0]
        tables = {
            r[0] for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type='table'")
        }
        if app_id != APPLICATION_ID or not {"runs", "trials"} <= tables:
            raise StoreError(
                f"{self.path} is an SQLite database of another application (application_id="
                f"{app_id:#x}, tables {sorted(tables)}); pass another --store path"
            )
        version = self.conn.execute("PRAGMA user_version").fetchall()[0][0]
        if version != SCHEMA_VERSION:
            newer = " (written by a newer theorem-check)" if version > SCHEMA_VERSION else ""
            raise StoreError(
                f"{self.path} has schema version {version}{newer}, this theorem-check reads "
                f"version {SCHEMA_VERSION}"
            )
        problems = [r[0] for r in self.conn.execute("PRAGMA quick_check")]
        if problems != ["ok"]:
            raise StoreError(
                f"{self.path} is a damaged theorem-check results store ({problems[0]}); "
                "pass another --store path"
            )

    def _prepare_for_writing(self):
        # SQLite answers a journal-mode change that meets another connection's lock with
        # SQLITE_BUSY at once, without its busy handler: wait here as the handler would
        deadline = time.monotonic() + _BUSY_TIMEOUT
        while True:
            try:
                self.conn.execute("PRAGMA journal_mode=WAL").fetchall()
                break
            except sqlite3.OperationalError as exc:
                if "locked" not in str(exc) or time.monotonic() > deadline:
                    raise self._unwritable(exc) from None
                time.sleep(0.01)
        self.conn.execute("PRAGMA synchronous=NORMAL")

    def _connect(self):
        if not self.readonly:
            try:
                # autocommit: each write below opens its own transaction explicitly
                return sqlite3.connect(self.path, timeout=_BUSY_TIMEOUT, isolation_level=None)
            except sqlite3.OperationalError as exc:
                raise StoreError(f"cannot open the results store {self.path}: {exc}") from None
        uri = "file:" + urllib.parse.quote(os.path.abspath(self.path))
        try:
            conn = sqlite3.connect(uri + "?mode=ro", uri=True, timeout=_BUSY_TIMEOUT)
            conn.execute("PRAGMA schema_version").fetchall()
            return conn
        except sqlite3.OperationalError:
            # a WAL store in a read-only folder cannot get its shared-memory file: read it as
            # an immutable file (valid while nobody writes to it)
            return sqlite3.connect(uri + "?immutable=1", uri=True, timeout=_BUSY_TIMEOUT)
        except sqlite3.DatabaseError as exc:
            raise self._error(exc) from None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self.conn.close()

    def _write(self, sql, args):
        """One statement in its own transaction; a failure (a full disk, a store made read-only
        since it was opened) raises :class:`StoreError`, keeping every trial stored before."""
        try:
            return self.conn.execute(sql, args)
        except sqlite3.Error as exc:
            raise StoreError(
                f"cannot write to the results store {self.path}: {exc}; what was stored before "
                "is kept (once the cause is fixed, `theorem-check run --resume --store "
                f"{self.path}` continues)"
            ) from None

    def _read(self, sql, args=()):
        try:
            return self.conn.execute(sql, args).fetchall()
        except sqlite3.DatabaseError as exc:
            raise self._error(exc) from None

    # ------------------------------------------------------------------ writing
    def new_run(self, *, version, seed, budget, plan):
        """Create a run; ``plan`` maps claim ids to their numbers of trials."""
        created = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        cur = self._write(
            "INSERT INTO runs (created, version, seed, budget, plan) VALUES (?, ?, ?, ?, ?)",
            (created, version, int(seed), budget, json.dumps(plan)),
        )
        return cur.lastrowid

    def delete_run_if_empty(self, run_id):
        """Remove a run that stored no trial (its command failed before the first one)."""
        self._write(
            "DELETE FROM runs WHERE run_id = ? AND NOT EXISTS "
            "(SELECT 1 FROM trials WHERE run_id = ?)",
            (run_id, run_id),
        )

    def add_trial(self, run_id, record):
        """Commit one finished trial (a dict from :func:`checks.runner.run_trial`)."""
        self._write(
            "INSERT OR IGNORE INTO trials (run_id, claim_id, trial, margin, held, outcome, "
            "error, seconds) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (
                run_id,
                record["claim_id"],
                record["trial"],
                record["margin"],
                None if record["held"] is None else int(record["held"]),
                json.dumps(record["outcome"], allow_nan=False) if record["outcome"] else None,
                record["error"],
                record["seconds"],
            ),
        )

    # ------------------------------------------------------------------ reading
    def run(self, run_id=None):
        """The run with this id, or the latest one; ``None`` if the store has no run."""
        query = "SELECT run_id, created, version, seed, budget, plan FROM runs "
        rows = self._read(
            query + ("WHERE run_id = ?" if run_id is not None else "ORDER BY run_id DESC LIMIT 1"),
            () if run_id is None else (run_id,),
        )
        if not rows:
            return None
        keys = ("run_id", "created", "version", "seed", "budget", "plan")
        out = dict(zip(keys, rows[0], strict=True))
        out["plan"] = json.loads(out["plan"])
        return out

    def done(self, run_id):
        """Set of (claim_id, trial) already stored for the run."""
        return set(self._read("SELECT claim_id, trial FROM trials WHERE run_id = ?", (run_id,)))

    def trials(self, run_id, claim_id=None):
        """Stored trials of a run (of one claim), ordered by claim and trial."""
        sql = (
            "SELECT claim_id, trial, margin, held, outcome, error, seconds FROM trials "
            "WHERE run_id = ?"
        )
        args = [run_id]
        if claim_id is not None:
            sql += " AND claim_id = ?"
            args.append(claim_id)
        rows = []
        for cid, trial, margin, held, outcome, error, seconds in self._read(
            sql + " ORDER BY claim_id, trial", args
        ):
            rows.append(
                {
                    "claim_id": cid,
                    "trial": trial,
                    "margin": margin,
                    "held": None if held is None else bool(held),
                    "outcome": json.loads(outcome) if outcome else None,
                    "error": error,
                    "seconds": seconds,
                }
            )
        return rows

    def latest_run_with(self, claim_id):
        """The id of the latest run that stored a trial of ``claim_id``, or None."""
        return self._read("SELECT MAX(run_id) FROM trials WHERE claim_id = ?", (claim_id,))[0][0]
