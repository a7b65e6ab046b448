"""The stored runs of a rule comparison (campaigns/rule_store.py): what is written is read back,
and a file that is not such a store is refused in one message naming it."""

from __future__ import annotations

import math
import sqlite3

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd.campaigns.rule_store import (
    STORE_NAME,
    RuleStoreError,
    read_rule_runs,
    write_rule_runs,
)

SETTINGS = {"scenario": "paper", "rate": 0.001, "horizon_s": 10.0, "kinds": ["hardover"]}


def test_runs_come_back_in_order_with_their_nan_peaks(tmp_path):
    runs = [{"set": "validation", "seed": k, "faults": []} for k in range(3)]
    rows = [
        {"status": "complete", "pairs": {"2->1": {"rms": {"peak": math.nan, "curve": None}}}},
        {"status": "complete", "pairs": {"2->1": {"rms": {"peak": 0.25, "curve": [[0.1, 1.0]]}}}},
        {"status": "nonfinite"},
    ]
    path = write_rule_runs(tmp_path / STORE_NAME, SETTINGS, runs, rows, {0: 0.012, 1: 0.009})
    got_settings, got_runs, got_rows, sigma = read_rule_runs(path)
    assert got_settings == SETTINGS
    assert got_runs == runs
    assert math.isnan(got_rows[0]["pairs"]["2->1"]["rms"]["peak"])
    assert got_rows[1:] == rows[1:]
    assert sigma == {0: 0.012, 1: 0.009}


def test_unequal_runs_and_rows_are_refused(tmp_path):
    with pytest.raises(ValueError, match="2 runs but 1 rows"):
        write_rule_runs(tmp_path / STORE_NAME, SETTINGS, [{}, {}], [{}], {})


def test_a_missing_file_names_the_command_that_writes_it(tmp_path):
    with pytest.raises(RuleStoreError, match=r"no such file.*formation-dfd rules"):
        read_rule_runs(tmp_path / STORE_NAME)


def test_a_file_that_is_not_sqlite_is_refused(tmp_path):
    path = tmp_path / STORE_NAME
    path.write_text("rules.json by mistake\n" * 100)
    with pytest.raises(RuleStoreError, match=f"{STORE_NAME}: not a rule comparison's store"):
        read_rule_runs(path)


def test_a_store_of_another_format_is_refused(tmp_path):
    path = write_rule_runs(tmp_path / STORE_NAME, SETTINGS, [], [], {})
    con = sqlite3.connect(path)
    with con:
        con.execute("UPDATE meta SET value = '\"formation-dfd rule runs 0\"' WHERE key = 'format'")
    con.close()
    with pytest.raises(RuleStoreError, match="format 'formation-dfd rule runs 0'"):
        read_rule_runs(path)


JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**53), 2**53) | st.floats(allow_nan=False),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=12,
)


@settings(max_examples=40, deadline=None)
@given(rows=st.lists(st.dictionaries(st.text(max_size=5), JSON, max_size=4), max_size=5))
def test_any_json_rows_come_back_as_written(tmp_path_factory, rows):
    path = tmp_path_factory.mktemp("store") / STORE_NAME
    runs = [{"seed": k} for k in range(len(rows))]
    assert read_rule_runs(write_rule_runs(path, SETTINGS, runs, rows, {})) == (
        SETTINGS,
        runs,
        rows,
        {},
    )


def test_partial_runs_of_other_settings_or_a_damaged_file_start_over(tmp_path):
    from formation_dfd.campaigns.rule_store import PartialRuns

    path = tmp_path / "part.sqlite"
    part = PartialRuns(path, SETTINGS)
    part.set_sigma({0: 0.012, 1: 0.009})
    part.add(0, {"status": "complete"})
    part.close()
    same = PartialRuns(path, dict(SETTINGS))
    assert same.sigma() == {0: 0.012, 1: 0.009} and same.rows() == {0: {"status": "complete"}}
    same.close()
    other = PartialRuns(path, {**SETTINGS, "rate": 0.01})
    assert other.sigma() is None and other.rows() == {}
    other.close()
    path.write_bytes(b"not SQLite" * 200)
    again = PartialRuns(path, SETTINGS)
    assert again.sigma() is None and again.rows() == {}
    again.remove()
    assert not path.exists()
