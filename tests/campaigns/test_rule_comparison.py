"""The comparison of evaluation rules (campaigns/rule_comparison.py, workflows/rules.py).

The offline rms rule is held to the loop's own rms (the same run's recorded ``rms`` trace at the
loop's step); the delays to a direct reading of the GLR statistic; the folder to its files.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from formation_dfd.campaigns.rule_comparison import (
    RuleComparisonSettings,
    first_reach,
    fly_rule_run,
    rule_run_params,
)
from formation_dfd.scenarios import load_scenario
from formation_dfd.scenarios.annotated_toml import scenario_to_toml


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory):
    """``paper`` cut to 70 s (the string forms up, then flies the first leg), evaluated by the
    rms window (so that the loop's recorded evaluation is the rms the offline rule rebuilds)."""
    path = tmp_path_factory.mktemp("rules") / "short.toml"
    scenario = load_scenario("paper").override(
        duration=70.0, faults=[], detection={"evaluation": "rms", "thresholds": "calibrated"}
    )
    path.write_text(scenario_to_toml(scenario))
    return str(path)


def _settings(scenario: str, **kw) -> RuleComparisonSettings:
    base = dict(
        scenario=scenario,
        calibration_runs=20,
        validation_runs=3,
        faulty_runs=2,
        kinds=("hardover",),
        armed_s=20.0,
        fault_window_s=(40.0, 55.0),
    )
    return RuleComparisonSettings(**{**base, **kw})


def test_offline_rms_is_the_loops(short_scenario):
    from formation_dfd.campaigns.spec import flight_scenario
    from formation_dfd.simulation.engine import simulate

    st = _settings(short_scenario)
    params = {"set": "validation", "seed": 3, "faults": []}
    row = fly_rule_run(params, st, {0: 0.05, 1: 0.05})
    base = load_scenario(short_scenario)
    sc = flight_scenario(base, recovery=False, faults=[]).override(record_interval=base.dt)
    result = simulate(sc, seed=3)
    t, tr = result.time, result.traces
    armed = t >= st.armed_s
    for v in range(1, sc.n_vehicles):
        loop = np.nanmax(np.fmax(tr.rms[armed, v, 0, 0], tr.rms[armed, v, 0, 1]))
        got = row["pairs"][f"{v + 1}->{v}"]["rms"]["peak"]
        # The loop's ring is re-summed each wrap, the offline rule uses a cumulative sum over
        # 7000 samples of ~1e-2 m²: they agree to ~1e-15 m; 1e-12 m bounds it.
        assert got == pytest.approx(float(loop), abs=1e-12)


def test_faulty_runs_are_reproducible_and_on_watched_vehicles():
    st = RuleComparisonSettings(calibration_runs=20, validation_runs=2, faulty_runs=5)
    a = rule_run_params(st, [1, 2, 3])
    assert a == rule_run_params(st, [1, 2, 3])
    faulty = [p for p in a if p["set"] == "faulty"]
    assert len(faulty) == 15
    assert {p["faults"][0]["vehicle"] for p in faulty} <= {1, 2, 3}
    assert all(60.0 <= p["faults"][0]["time"] <= 240.0 for p in faulty)
    seeds = [p["seed"] for p in a if p["set"] != "faulty"]
    assert len(set(seeds)) == len(seeds)  # calibration and validation seeds are disjoint


def _fake_fly(params, settings, sigma):
    """A run of a comparison without its flight: σ sums of 0.1 m, then a row naming its seed
    and the σ it was given (module level: the pool's processes unpickle it by name)."""
    if sigma is None:
        return {"status": "complete", "sums": {0: [1.0, 100.0]}}
    return {"status": "complete", "pairs": {}, "seed": params["seed"], "sigma": sigma[0]}


def test_a_stopped_comparison_resumes_without_flying_its_recorded_runs(tmp_path, monkeypatch):
    from formation_dfd.campaigns import rule_comparison
    from formation_dfd.campaigns.rule_store import PartialRuns

    monkeypatch.setattr(rule_comparison, "fly_rule_run", _fake_fly)
    st = RuleComparisonSettings(
        calibration_runs=20, validation_runs=3, faulty_runs=1, kinds=("hardover",)
    )
    runs, rows, sigma = rule_comparison.run_all(st, workers=1)
    assert sigma == {0: 0.1} and [r["seed"] for r in rows] == [p["seed"] for p in runs]
    # A stop after σ (kept as 0.25 here, to see where it comes from) and every other run:
    part = PartialRuns(tmp_path / "part.sqlite", st.to_dict())
    part.set_sigma({0: 0.25})
    for i in range(0, len(runs), 2):
        part.add(i, {**rows[i], "kept": True})
    again, resumed, sigma2 = rule_comparison.run_all(st, workers=1, partial=part)
    assert again == runs and sigma2 == {0: 0.25}
    assert [("kept" in r) for r in resumed] == [i % 2 == 0 for i in range(len(runs))]
    assert all(r["sigma"] == 0.25 for i, r in enumerate(resumed) if i % 2)
    assert [r["seed"] for r in resumed] == [p["seed"] for p in runs]
    assert set(part.rows()) == set(range(len(runs)))  # the fresh rows were kept as they came


def test_first_reach_reads_the_running_maximum():
    curve = [[0.0, 1.0], [0.1, 2.0, 0.5], [0.3, 5.0, 1.5]]
    assert first_reach(curve, 1.5) == (0.1, 0.5)
    assert first_reach(curve, 5.0) == (0.3, 1.5)
    assert first_reach(curve, 5.1) == (None, None)
    assert first_reach(None, 1.0) == (None, None)


@pytest.mark.slow
def test_compare_rules_writes_the_folder(short_scenario, tmp_path):
    from formation_dfd.workflows.rules import compare_rules

    st = _settings(short_scenario)
    out = tmp_path / "rules"
    doc = compare_rules(st, out, workers=2, progress=False)
    assert {p.name for p in out.iterdir()} >= {
        "rules.json",
        "summary.md",
        "rules_roc.png",
        "rules_delays.png",
    }
    stored = json.loads((out / "rules.json").read_text())
    assert stored["format"] == "formation-dfd rules 1"
    assert set(stored["rules"]) == {"rms", "cusum", "glr"}
    assert doc["fastest"]["rule"] in {"rms", "cusum", "glr"}
    for d in doc["rules"].values():
        assert d["false_alarm"]["n"] == 3
        assert len(d["roc"]) >= 5
        # Thresholds rise with the factor, so false alarms can only fall along the ROC.
        rates = [p["false_alarm"]["k"] for p in d["roc"]]
        assert rates == sorted(rates, reverse=True)
        assert all(math.isfinite(j) and j > 0 for j in d["thresholds"].values())
    hard = doc["rules"]["glr"]["delay"]["hardover"]
    assert hard["runs"] == 2
    assert "## ROC over the threshold factor" in (out / "summary.md").read_text()
    # The stored runs give the document back: formation-dfd analyze at the folder's own rate
    # and horizon rewrites rules.json to the number, flying nothing.
    from formation_dfd.cli import main

    assert (out / "rules_runs.sqlite").is_file()
    assert main(["analyze", str(out)]) == 0
    again = json.loads((out / "analysis" / "rules.json").read_text())
    assert again.pop("analysis")["runs_read"] == 20 + 3 + 2
    assert again == stored
