"""The runs of a rule comparison, stored: what ``formation-dfd analyze`` reads back.

``formation-dfd rules`` flies its runs once (:mod:`formation_dfd.campaigns.rule_comparison`)
and keeps, per run, its parameters and its row: for each pair and each rule the fault-free
peak of the statistic and, after a fault, the running maximum's curve. That is everything the
comparison's figures are computed from, so :func:`formation_dfd.workflows.rules.analyze_rules`
recomputes every rule's thresholds, false alarms, delays and ROC at another target rate or
horizon without flying anything again.

The file is SQLite (``DIR/rules_runs.sqlite``), two tables::

    meta(key TEXT PRIMARY KEY, value TEXT)           format, settings, σ per class (JSON)
    runs(idx INTEGER PRIMARY KEY, params TEXT, row TEXT)   one run each, in flight order (JSON)

It is written into the folder's staging copy, whole, before the folder replaces the old one.
While the runs are flown, each is kept as it comes back in ``.DIR.rules-partial.sqlite`` beside
the folder (:class:`PartialRuns`): a stopped ``formation-dfd rules`` resumes from there, and
the file is removed once the folder is whole.

>>> from formation_dfd.campaigns.rule_store import STORE_FORMAT, STORE_NAME
>>> STORE_NAME, STORE_FORMAT
('rules_runs.sqlite', 'formation-dfd rule runs 1')
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from formation_dfd.errors import FormationDFDError

__all__ = [
    "STORE_FORMAT",
    "STORE_NAME",
    "PartialRuns",
    "RuleStoreError",
    "partial_path",
    "read_rule_runs",
    "write_rule_runs",
]

STORE_NAME = "rules_runs.sqlite"
STORE_FORMAT = "formation-dfd rule runs 1"


class RuleStoreError(FormationDFDError, ValueError):
    """A rule comparison's store that cannot be read; the message names the file and the fix."""


def write_rule_runs(
    path: str | Path,
    settings: dict[str, Any],
    runs: Sequence[dict[str, Any]],
    rows: Sequence[dict[str, Any]],
    sigma: dict[int, float],
) -> Path:
    """Write a comparison's runs to a new SQLite file at ``path``.

    Parameters
    ----------
    path : path
        The file to create (it must not exist: the folder's staging copy is new).
    settings : dict
        :meth:`RuleComparisonSettings.to_dict`.
    runs, rows : sequences of dict
        :func:`~formation_dfd.campaigns.rule_comparison.rule_run_params` and the rows of
        :func:`~formation_dfd.campaigns.rule_comparison.fly_rule_run`, in the same order.
    sigma : dict
        Design class -> σ (m), the fault-free rms of one axis of the residue.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_rule_runs(pathlib.Path(d) / "r.sqlite", {"rate": 0.001},
    ...                         [{"seed": 0}], [{"status": "complete"}], {0: 0.01})
    ...     read_rule_runs(p)[1:]
    ([{'seed': 0}], [{'status': 'complete'}], {0: 0.01})
    """
    from formation_dfd.campaigns.worker import json_ready

    if len(runs) != len(rows):
        raise ValueError(f"{len(runs)} runs but {len(rows)} rows")
    path = Path(path)
    con = sqlite3.connect(path)
    try:
        with con:
            con.execute("CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT NOT NULL)")
            con.execute(
                "CREATE TABLE runs(idx INTEGER PRIMARY KEY, params TEXT NOT NULL, "
                "row TEXT NOT NULL)"
            )
            meta = {
                "format": STORE_FORMAT,
                "settings": settings,
                "sigma": {str(c): s for c, s in sigma.items()},
            }
            con.executemany(
                "INSERT INTO meta VALUES (?, ?)",
                [(k, json.dumps(json_ready(v), allow_nan=False)) for k, v in meta.items()],
            )
            # NaN peaks (a pair never armed) are kept: JSON's NaN literal, which json reads back.
            con.executemany(
                "INSERT INTO runs VALUES (?, ?, ?)",
                [
                    (i, json.dumps(p), json.dumps(r))
                    for i, (p, r) in enumerate(zip(runs, rows, strict=True))
                ],
            )
    finally:
        con.close()
    return path


def read_rule_runs(
    path: str | Path,
) -> tuple[dict[str, Any], list[dict[str, Any]], list[dict[str, Any]], dict[int, float]]:
    """(settings, runs, rows, σ per design class) of a store written by :func:`write_rule_runs`.

    Raises
    ------
    RuleStoreError
        The file is missing, not SQLite, or not a rule comparison's store of this format.
    """
    path = Path(path)
    if not path.is_file():
        raise RuleStoreError(
            f"{path}: no such file (a folder of 'formation-dfd rules SCENARIO --out DIR' holds "
            "it; one written before the runs were stored has to be made again)"
        )
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        try:
            meta = {k: json.loads(v) for k, v in con.execute("SELECT key, value FROM meta")}
            stored = con.execute("SELECT params, row FROM runs ORDER BY idx").fetchall()
        finally:
            con.close()
    except sqlite3.DatabaseError as exc:
        raise RuleStoreError(
            f"{path}: not a rule comparison's store ({exc}); make the folder again with "
            "'formation-dfd rules SCENARIO --out DIR'"
        ) from None
    if meta.get("format") != STORE_FORMAT:
        raise RuleStoreError(
            f"{path}: format {meta.get('format')!r}, expected {STORE_FORMAT!r}; make the folder "
            "again with this version's 'formation-dfd rules'"
        )
    runs = [json.loads(p) for p, _ in stored]
    rows = [json.loads(r) for _, r in stored]
    sigma = {int(c): float(s) for c, s in meta["sigma"].items()}
    return meta["settings"], runs, rows, sigma


class PartialRuns:
    """The runs of a comparison not yet finished, kept in SQLite beside its folder, so that the
    same command, stopped, resumes where it was: σ once computed, then each run's row as it
    comes back (committed one by one).

    A file made for other settings is started over. :meth:`remove` deletes it once the
    folder is written whole.

    Parameters
    ----------
    path : path
        The file (``.DIR.rules-partial.sqlite`` beside ``DIR``: :func:`partial_path`).
    settings : dict
        :meth:`RuleComparisonSettings.to_dict` of the comparison.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d) / "part.sqlite"
    ...     part = PartialRuns(p, {"rate": 0.001})
    ...     part.set_sigma({0: 0.012})
    ...     part.add(3, {"status": "complete"})
    ...     part.close()
    ...     again = PartialRuns(p, {"rate": 0.001})
    ...     again.sigma(), again.rows()
    ({0: 0.012}, {3: {'status': 'complete'}})
    """

    def __init__(self, path: str | Path, settings: dict[str, Any]) -> None:
        self.path = Path(path)
        wanted = json.dumps(settings, sort_keys=True)
        try:
            self._con = self._open(wanted)
        except sqlite3.DatabaseError:  # damaged (a disk full, a kill mid-write): start over
            self.path.unlink(missing_ok=True)
            self._con = self._open(wanted)

    def _open(self, wanted: str) -> sqlite3.Connection:
        con = sqlite3.connect(self.path)
        with con:
            con.execute("CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value TEXT)")
            con.execute("CREATE TABLE IF NOT EXISTS runs(idx INTEGER PRIMARY KEY, row TEXT)")
            got = con.execute("SELECT value FROM meta WHERE key = 'settings'").fetchone()
            if got is None or got[0] != wanted:
                con.execute("DELETE FROM runs")
                con.execute("DELETE FROM meta")
                con.execute("INSERT INTO meta VALUES ('settings', ?)", (wanted,))
        return con

    def sigma(self) -> dict[int, float] | None:
        """σ per design class, if the σ runs were flown."""
        got = self._con.execute("SELECT value FROM meta WHERE key = 'sigma'").fetchone()
        return None if got is None else {int(c): float(s) for c, s in json.loads(got[0]).items()}

    def set_sigma(self, sigma: dict[int, float]) -> None:
        """Keep σ (float JSON round-trips exactly: a resumed comparison flies the same rows)."""
        with self._con:
            self._con.execute(
                "INSERT OR REPLACE INTO meta VALUES ('sigma', ?)",
                (json.dumps({str(c): s for c, s in sigma.items()}),),
            )

    def rows(self) -> dict[int, dict[str, Any]]:
        """The rows recorded so far, by run index."""
        return {i: json.loads(r) for i, r in self._con.execute("SELECT idx, row FROM runs")}

    def add(self, index: int, row: dict[str, Any]) -> None:
        """Record run ``index``'s row."""
        with self._con:
            self._con.execute("INSERT OR REPLACE INTO runs VALUES (?, ?)", (index, json.dumps(row)))

    def close(self) -> None:
        self._con.close()

    def remove(self) -> None:
        """Close and delete the file."""
        self.close()
        self.path.unlink(missing_ok=True)


def partial_path(out: str | Path) -> Path:
    """Where the unfinished runs of the comparison written to ``out`` are kept: beside it.

    Examples
    --------
    >>> partial_path("results/rules").as_posix()
    'results/.rules.rules-partial.sqlite'
    """
    out = Path(out)
    return out.parent / f".{out.name}.rules-partial.sqlite"
