"""``formation-dfd analyze`` on a rules folder (workflows/rules.py, ``analyze_rules``): the stored
runs are read back, a shorter horizon is read from the stored curves, a longer one is refused.

Synthetic stores: a comparison's full flight is the slow test of
tests/campaigns/test_rule_comparison.py, which also checks that the folder's own settings give
back its rules.json.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from formation_dfd.campaigns.rule_comparison import RuleComparisonSettings
from formation_dfd.campaigns.rule_store import STORE_NAME, write_rule_runs
from formation_dfd.workflows.analyze import analyze_campaign
from formation_dfd.workflows.rules import analyze_rules

RULES = ("rms", "cusum", "glr")


def _store(folder, onset_delay_s: float = 4.0):
    """20 calibration and 10 validation fault-free runs (peaks drawn from a Gumbel law, seeded)
    and one hardover whose every rule's running maximum reaches 100x the peaks at
    ``onset_delay_s``."""
    st = RuleComparisonSettings(
        calibration_runs=20, validation_runs=10, faulty_runs=1, kinds=("hardover",)
    )
    rng = np.random.default_rng(7)
    runs, rows = [], []
    for k in range(30):
        runs.append({"set": "calibration" if k < 20 else "validation", "seed": k, "faults": []})
        peaks = 1.0 + 0.05 * rng.gumbel(size=len(RULES))
        rows.append(
            {
                "status": "complete",
                "pairs": {
                    "2->1": {
                        r: {"peak": float(p), "curve": None}
                        for r, p in zip(RULES, peaks, strict=True)
                    }
                },
            }
        )
    fault = {"vehicle": 1, "motor": 1, "time": 100.0, "kind": "hardover", "effectiveness": 0.5}
    runs.append({"set": "faulty", "seed": 10_000, "faults": [fault]})
    curve = [[0.0, 0.5], [onset_delay_s, 100.0]]
    rows.append(
        {
            "status": "complete",
            "pairs": {"2->1": {r: {"peak": float("nan"), "curve": curve} for r in RULES}},
        }
    )
    folder.mkdir(parents=True, exist_ok=True)
    write_rule_runs(folder / STORE_NAME, st.to_dict(), runs, rows, {0: 0.01, 1: 0.01})
    return folder


def test_the_folders_horizon_finds_the_fault_and_a_shorter_one_does_not(tmp_path):
    folder = _store(tmp_path / "rules")
    full = analyze_rules(folder, write=False)
    short = analyze_rules(folder, horizon_s=3.0, write=False)
    for rule in RULES:
        assert full["rules"][rule]["delay"]["hardover"]["found"] == 1
        assert full["rules"][rule]["delay"]["hardover"]["median_s"] == 4.0
        assert short["rules"][rule]["delay"]["hardover"]["found"] == 0
    assert full["analysis"] == {
        "target_rate": 0.001,
        "horizon_s": 10.0,
        "flown_with": {"rate": 0.001, "horizon_s": 10.0},
        "runs_read": 31,
    }


def test_a_higher_target_rate_lowers_every_rules_thresholds(tmp_path):
    folder = _store(tmp_path / "rules")
    strict = analyze_rules(folder, target_rate=1e-3, write=False)
    loose = analyze_rules(folder, target_rate=1e-1, write=False)
    for rule in RULES:
        assert loose["rules"][rule]["factor"] < strict["rules"][rule]["factor"]


def test_a_horizon_beyond_the_flown_one_or_a_rate_out_of_range_is_refused(tmp_path):
    folder = _store(tmp_path / "rules")
    with pytest.raises(ValueError, match=r"--target-rate: 1.5 must lie strictly between 0 and 1"):
        analyze_rules(folder, target_rate=1.5, write=False)
    with pytest.raises(ValueError, match=r"--horizon: at most 10 s"):
        analyze_rules(folder, horizon_s=20.0, write=False)


def test_analyze_takes_a_rules_folder_and_writes_its_analysis(tmp_path):
    folder = _store(tmp_path / "rules")
    (folder / "rules.json").write_text("{}\n")  # what marks a folder of formation-dfd rules
    doc = analyze_campaign(folder, figures=False)
    assert set(doc["rules"]) == set(RULES)
    written = json.loads((folder / "analysis" / "rules.json").read_text())
    assert written["analysis"]["runs_read"] == 31
    summary = (folder / "analysis" / "summary.md").read_text()
    assert "Recomputed by `formation-dfd analyze` from the 31 stored runs" in summary
