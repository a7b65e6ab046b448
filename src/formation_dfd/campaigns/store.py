"""A campaign's SQLite store: ``DIR/campaign.sqlite``, one row per finished run and one per
fault of it.

Tables (:data:`SCHEMA`):

* ``campaign``: key/value: ``format`` (:data:`FORMAT`), ``spec`` (canonical JSON),
  ``spec_hash`` (its sha256), ``created``, ``software``;
* ``runs``, keyed by ``run_key`` (the first 20 hex digits of the sha256 of the run's canonical
  params JSON, :func:`~formation_dfd.campaigns.spec.run_key`): ``params`` (canonical JSON:
  scenario, seed, trajectory, n_vehicles, noise_scale, model_error, threshold_scale, recovery,
  ``faults``: a list of {vehicle, motor, time, kind, effectiveness}, empty when fault-free),
  status (``complete`` / ``nan_value`` / ``failed``), error, wall time, software, finished_at,
  ``n_faults``, ``n_detected`` (faults detected), the alarm counts (every one, the false
  ones of any cause, those of cause ``fault_free``), and as JSON: the alarms with their cause,
  per pair ``"W->J"`` (1-based) the peak rms before the first fault (m), J_th (m) and the
  envelope {peak_ratio, first_cross_s: {scale: first time or null}} over
  :data:`ENVELOPE_SCALES` (which samples are "before" and "after": the worker's docstring);
* ``run_faults``, keyed by (``run_key``, ``fault_index``), one row per fault of a run (in the
  order of params ``faults``): vehicle, motor, kind, size (the effectiveness kept by a loss of
  effectiveness, NULL for the other kinds), time (t_f, s), detected (1/0; NULL when the run
  failed), detected_by, delay_s (after this fault's own t_f).

Every finished run is recorded at once, its row and its faults' in one transaction,
``INSERT OR IGNORE`` on the keys: a campaign killed at any moment keeps every run recorded
before, and started again skips them (:meth:`CampaignStore.finished_keys`); a run that arrives
twice (a task Dask re-ran after a worker died) is recorded once. WAL mode: a reader (the
analysis) never blocks the writer. A DIR holds one campaign: a spec whose hash differs is
refused, and so is a store of another format (format 1 held one fault per run).
"""

from __future__ import annotations

import datetime
import hashlib
import json
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from formation_dfd.errors import CommandFailed, FormationDFDError

__all__ = [
    "DB_NAME",
    "ENVELOPE_SCALES",
    "FAULTS_PARQUET_NAME",
    "FAULT_COLUMNS",
    "FORMAT",
    "PARQUET_NAME",
    "RUN_COLUMNS",
    "CampaignStore",
    "StoreError",
]

FORMAT = "formation-dfd campaign 2"
DB_NAME = "campaign.sqlite"
PARQUET_NAME = "runs.parquet"
FAULTS_PARQUET_NAME = "run_faults.parquet"

ENVELOPE_SCALES = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.4, 1.6, 1.8, 2.0, 2.5, 3.0)
"""Threshold scales s of the stored rms envelope: per pair, the first time after the fault at
which rms >= s x J_th (mc-schema)."""

SCHEMA = """
CREATE TABLE IF NOT EXISTS campaign (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
  run_key TEXT PRIMARY KEY,
  params TEXT NOT NULL,
  status TEXT NOT NULL,
  error TEXT,
  wall_s REAL,
  software TEXT NOT NULL,
  finished_at TEXT NOT NULL,
  n_faults INTEGER NOT NULL,
  n_detected INTEGER,
  n_alarms INTEGER,
  n_false_alarms INTEGER,
  n_fault_free_alarms INTEGER,
  alarms TEXT,
  peaks TEXT,
  thresholds TEXT,
  envelope TEXT
);
CREATE TABLE IF NOT EXISTS run_faults (
  run_key TEXT NOT NULL REFERENCES runs (run_key),
  fault_index INTEGER NOT NULL,
  vehicle INTEGER NOT NULL,
  motor INTEGER NOT NULL,
  kind TEXT NOT NULL,
  size REAL,
  time REAL NOT NULL,
  detected INTEGER,
  detected_by INTEGER,
  delay_s REAL,
  PRIMARY KEY (run_key, fault_index)
);
"""

RUN_COLUMNS = (
    "run_key",
    "params",
    "status",
    "error",
    "wall_s",
    "software",
    "finished_at",
    "n_faults",
    "n_detected",
    "n_alarms",
    "n_false_alarms",
    "n_fault_free_alarms",
    "alarms",
    "peaks",
    "thresholds",
    "envelope",
)
FAULT_COLUMNS = (
    "run_key",
    "fault_index",
    "vehicle",
    "motor",
    "kind",
    "size",
    "time",
    "detected",
    "detected_by",
    "delay_s",
)
_JSON_COLUMNS = ("alarms", "peaks", "thresholds", "envelope")


class StoreError(FormationDFDError):
    """DIR holds another campaign, or a file that is not a campaign store (exit status 2)."""


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


class CampaignStore:
    """``DIR/campaign.sqlite``: open with :meth:`create_or_open` (or :meth:`open` to read)."""

    def __init__(self, path: Path, connection: sqlite3.Connection) -> None:
        self.path = path
        self.connection = connection

    # ------------------------------------------------------------------ opening
    @classmethod
    def create_or_open(
        cls, folder: str | Path, spec_json: str, software: str | None = None
    ) -> CampaignStore:
        """The store of ``folder`` for the campaign ``spec_json`` (canonical JSON).

        Creates the folder and the database if new. An existing database must be a campaign
        store of the same spec (same sha256): otherwise :class:`StoreError`, saying to use
        another DIR.
        """
        from formation_dfd.versions import __version__

        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise StoreError(f"--out: {folder} exists and is not a folder; give a folder DIR")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CommandFailed(f"--out: cannot create {folder}: {exc.strerror}") from None
        path = folder / DB_NAME
        fresh = not path.exists()
        if not fresh:
            store = cls.open(folder)
            theirs = store.meta().get("spec_hash")
            ours = hashlib.sha256(spec_json.encode()).hexdigest()
            if theirs != ours:
                store.close()
                raise StoreError(
                    f"--out: {folder} holds another campaign (its spec differs from this one: "
                    f"spec_hash {str(theirs)[:12]}... against {ours[:12]}...); give another DIR "
                    "(or the spec and options it was started with, to resume it)"
                )
            return store
        connection = _connect(path)
        try:
            with connection:
                connection.executescript(SCHEMA)
                meta = {
                    "format": FORMAT,
                    "spec": spec_json,
                    "spec_hash": hashlib.sha256(spec_json.encode()).hexdigest(),
                    "created": _now(),
                    "software": software or __version__,
                }
                connection.executemany(
                    "INSERT OR IGNORE INTO campaign (key, value) VALUES (?, ?)", meta.items()
                )
        except sqlite3.Error as exc:
            connection.close()
            raise CommandFailed(f"--out: cannot write {path}: {exc}") from None
        return cls(path, connection)

    @classmethod
    def open(cls, folder: str | Path) -> CampaignStore:
        """An existing campaign store; :class:`StoreError` if there is none or it is not one."""
        path = Path(folder) / DB_NAME
        if not path.is_file():
            raise StoreError(f"{folder}: no {DB_NAME} here; is it a campaign folder?")
        try:
            connection = _connect(path)
        except sqlite3.DatabaseError:
            raise StoreError(f"{path} is not a campaign store; give another DIR") from None
        try:
            rows = dict(connection.execute("SELECT key, value FROM campaign").fetchall())
            if rows.get("format") == FORMAT:
                connection.execute("SELECT run_key FROM runs LIMIT 1").fetchall()
                connection.execute("SELECT run_key FROM run_faults LIMIT 1").fetchall()
        except sqlite3.DatabaseError:
            connection.close()
            raise StoreError(
                f"{path} is not a campaign store (no campaign, runs and run_faults tables); "
                "give another DIR"
            ) from None
        if rows.get("format") != FORMAT:
            connection.close()
            why = (
                " (format 1 held one fault per run; it is read by formation-dfd analyze but "
                "not resumed)"
                if rows.get("format") == "formation-dfd campaign 1"
                else ""
            )
            raise StoreError(
                f"{path} is not a campaign store of format {FORMAT!r} (its format: "
                f"{rows.get('format')!r}{why}); give another DIR"
            )
        return cls(path, connection)

    def close(self) -> None:
        """Checkpoint the write-ahead log into the database and leave it in rollback-journal
        mode: at rest DIR holds ``campaign.sqlite`` alone, and a read-only reader (``analyze``)
        creates no ``-wal``/``-shm`` files beside it. The next writer turns WAL on again. If
        another connection still uses the database, the mode change waits for it, harmlessly.
        """
        try:
            self.connection.execute("PRAGMA journal_mode=DELETE")
        except sqlite3.OperationalError:  # another connection holds it: it keeps WAL
            pass
        self.connection.close()

    def __enter__(self) -> CampaignStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ reading
    def meta(self) -> dict[str, str]:
        """The ``campaign`` table as a dict."""
        return dict(self.connection.execute("SELECT key, value FROM campaign").fetchall())

    def finished_keys(self) -> set[str]:
        """The run_keys recorded (whatever their status)."""
        return {k for (k,) in self.connection.execute("SELECT run_key FROM runs")}

    def counts(self) -> dict[str, int]:
        """Runs recorded per status."""
        rows = self.connection.execute("SELECT status, COUNT(*) FROM runs GROUP BY status")
        return dict(rows.fetchall())

    def rows(self) -> list[dict[str, Any]]:
        """Every recorded run as a dict of the columns (JSON columns as text)."""
        cur = self.connection.execute(f"SELECT {', '.join(RUN_COLUMNS)} FROM runs ORDER BY rowid")
        return [dict(zip(RUN_COLUMNS, row, strict=True)) for row in cur]

    def fault_rows(self) -> list[dict[str, Any]]:
        """Every recorded fault (table run_faults) as a dict of the columns, in the order of
        the runs and of each run's faults."""
        cols = ", ".join(f"f.{c}" for c in FAULT_COLUMNS)
        cur = self.connection.execute(
            f"SELECT {cols} FROM run_faults f JOIN runs r USING (run_key) "
            "ORDER BY r.rowid, f.fault_index"
        )
        return [dict(zip(FAULT_COLUMNS, row, strict=True)) for row in cur]

    # ------------------------------------------------------------------ writing
    def record(self, records: Iterable[dict[str, Any]]) -> int:
        """Record finished runs, one transaction each (the run and its faults); returns how
        many were new.

        ``records``: dicts with the columns of ``runs`` (``run_key``, ``params``, ``status``,
        ...; JSON columns may be given as Python objects) and under ``"faults"`` a list of
        dicts with the columns of ``run_faults`` (``run_key`` may be left out). A run already
        recorded is ignored, its faults with it.
        """
        new = 0
        sql = (
            f"INSERT OR IGNORE INTO runs ({', '.join(RUN_COLUMNS)}) "
            f"VALUES ({', '.join('?' for _ in RUN_COLUMNS)})"
        )
        fault_sql = (
            f"INSERT OR IGNORE INTO run_faults ({', '.join(FAULT_COLUMNS)}) "
            f"VALUES ({', '.join('?' for _ in FAULT_COLUMNS)})"
        )
        for rec in records:
            row = _row(rec)
            faults = [
                [{**f, "run_key": rec["run_key"]}.get(c) for c in FAULT_COLUMNS]
                for f in rec.get("faults") or ()
            ]
            with self.connection:  # one transaction per record: committed before the next
                cur = self.connection.execute(sql, row)
                if cur.rowcount:  # a run recorded before keeps the faults it came with
                    self.connection.executemany(fault_sql, faults)
            new += cur.rowcount
        return new

    def export_parquet(self, folder: str | Path | None = None) -> tuple[Path, Path]:
        """Write every run to ``runs.parquet`` and every fault to ``run_faults.parquet`` in
        ``folder`` (default DIR): one column per column of the tables, JSON columns as strings,
        the ``campaign`` table as the files' metadata; returns both paths."""
        import pyarrow as pa

        folder = self.path.parent if folder is None else Path(folder)
        real = {"wall_s", "size", "time", "delay_s"}
        whole = {"n_faults", "n_detected", "n_alarms", "n_false_alarms", "n_fault_free_alarms"}
        whole |= {"fault_index", "vehicle", "motor", "detected", "detected_by"}

        def kind(c: str):
            return pa.float64() if c in real else pa.int64() if c in whole else pa.string()

        meta = dict(self.meta().items())
        out = []
        for name, rows, columns in (
            (PARQUET_NAME, self.rows(), RUN_COLUMNS),
            (FAULTS_PARQUET_NAME, self.fault_rows(), FAULT_COLUMNS),
        ):
            table = pa.table(
                {c: pa.array([r[c] for r in rows], type=kind(c)) for c in columns}, metadata=meta
            )
            out.append(_write_parquet(table, folder / name))
        return out[0], out[1]


def _write_parquet(table, path: Path) -> Path:
    import pyarrow.parquet as pq

    tmp = path.with_name(path.name + ".part")
    pq.write_table(table, tmp)
    tmp.replace(path)  # whole or not at all
    return path


def _connect(path: Path) -> sqlite3.Connection:
    connection = sqlite3.connect(path, timeout=30.0, isolation_level=None)
    # isolation_level=None + "with connection" would not open a transaction: use the default
    # deferred mode instead and let `with` commit.
    connection.isolation_level = "DEFERRED"
    connection.execute("PRAGMA journal_mode=WAL")
    # FULL: a record survives a power cut, not only a killed process (WAL's NORMAL would not).
    connection.execute("PRAGMA synchronous=FULL")
    return connection


def _row(rec: dict[str, Any]) -> Sequence[Any]:
    out = []
    for c in RUN_COLUMNS:
        value = rec.get(c)
        if c in _JSON_COLUMNS and value is not None and not isinstance(value, str):
            value = json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
        elif c == "params" and not isinstance(value, str):
            value = json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)
        out.append(value)
    return out
