"""The SQLite store: resume, nothing recorded twice, another spec refused, Parquet export."""

from __future__ import annotations

import json
import sqlite3

import pyarrow.parquet as pq
import pytest

from formation_dfd.campaigns.store import (
    DB_NAME,
    ENVELOPE_SCALES,
    FORMAT,
    CampaignStore,
    StoreError,
)


def _row(key: str, status: str = "complete") -> dict:
    return {
        "run_key": key,
        "params": {"seed": 1, "fault": None},
        "status": status,
        "error": None if status == "complete" else "ValueError: boom",
        "wall_s": 0.1,
        "software": "0.1.0",
        "finished_at": "2026-01-01T00:00:00+00:00",
        "n_alarms": 0,
        "alarms": [],
        "peaks": {"2->1": 0.1},
        "thresholds": {"2->1": 0.18},
        "envelope": {"2->1": {"peak_ratio": 0.55, "first_cross_s": {"1.0": None}}},
    }


def test_records_once_and_resumes(tmp_path):
    with CampaignStore.create_or_open(tmp_path / "c", '{"a":1}') as store:
        assert store.record([_row("k1"), _row("k2", "failed")]) == 2
        assert store.record([_row("k1")]) == 0  # a batch that arrives twice
    with CampaignStore.create_or_open(tmp_path / "c", '{"a":1}') as store:
        assert store.finished_keys() == {"k1", "k2"}
        assert store.counts() == {"complete": 1, "failed": 1}
        meta = store.meta()
    assert meta["format"] == FORMAT and json.loads(meta["spec"]) == {"a": 1}
    assert len(meta["spec_hash"]) == 64
    # WAL while the store is open (records survive a kill), a plain database file at rest.
    with CampaignStore.create_or_open(tmp_path / "c", '{"a":1}') as store:
        assert store.connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    db = sqlite3.connect(tmp_path / "c" / DB_NAME)
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == [DB_NAME]
    (params, peaks) = db.execute("SELECT params, peaks FROM runs WHERE run_key='k1'").fetchone()
    assert params == '{"fault":null,"seed":1}' and json.loads(peaks) == {"2->1": 0.1}


def test_another_spec_is_refused(tmp_path):
    CampaignStore.create_or_open(tmp_path, '{"a":1}').close()
    with pytest.raises(StoreError, match=r"holds another campaign.*give another DIR"):
        CampaignStore.create_or_open(tmp_path, '{"a":2}')


def test_a_foreign_sqlite_is_refused(tmp_path):
    db = sqlite3.connect(tmp_path / DB_NAME)
    db.execute("CREATE TABLE things (x)")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match="not a campaign store"):
        CampaignStore.create_or_open(tmp_path, "{}")
    (tmp_path / "f").write_text("x")
    with pytest.raises(StoreError, match="not a folder"):
        CampaignStore.create_or_open(tmp_path / "f", "{}")


def test_parquet_export(tmp_path):
    with CampaignStore.create_or_open(tmp_path, "{}") as store:
        store.record([_row("k1"), _row("k2", "nan_value")])
        path = store.export_parquet()
    table = pq.read_table(path)
    assert table.num_rows == 2 and "envelope" in table.column_names
    assert table.column("status").to_pylist() == ["complete", "nan_value"]
    assert table.schema.metadata[b"format"] == FORMAT.encode()


def test_envelope_scales_cover_the_threshold():
    assert 1.0 in ENVELOPE_SCALES and list(ENVELOPE_SCALES) == sorted(ENVELOPE_SCALES)
