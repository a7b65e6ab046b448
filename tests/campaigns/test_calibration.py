"""``formation-dfd thresholds``: calibrated thresholds from fault-free runs (issue 7, item 3).

A short calibration (4 vehicles, 30 s, 3 seeds) gives the same peaks bit for bit on spawned
processes and in this one alone; its file loads and a scenario can name it; the rules' arithmetic;
the seeds stay off the false-alarm checks' 0..999; bad input ends in one line, nothing written;
Ctrl-C stops the spawned processes too.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import formation_dfd
from formation_dfd.campaigns import calibration as cal
from formation_dfd.cli import main
from formation_dfd.designs.thresholds_file import THRESHOLDS_FORMAT, load_threshold_file
from formation_dfd.scenarios import load_scenario

SHORT = ["paper", "--vehicles", "4", "--duration", "30", "--seeds", "3"]


@pytest.fixture(scope="module")
def short_scenario():
    # The rms window's peaks (the bounds below are rms levels; paper itself flies the GLR).
    return load_scenario("paper").override(
        n_vehicles=4,
        duration=30.0,
        faults=[],
        detection={"evaluation": "rms", "thresholds": "calibrated"},
    )


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The short calibration written twice: ``--workers 2`` (so little work stays in this
    process: SPAWN_WORTH_S) and ``--workers 1``."""
    root = tmp_path_factory.mktemp("thresholds")
    out = {}
    for workers in ("2", "1"):
        out[workers] = root / f"w{workers}"
        assert main(["thresholds", *SHORT, "--workers", workers, "--out", str(out[workers])]) == 0
    return out


def _doc(folder: Path) -> dict:
    return json.loads((folder / "thresholds.json").read_text(encoding="utf-8"))


# ---------------------------------------------------------------------- the rules
def test_max_margin_is_the_largest_peak_times_one_plus_the_margin():
    assert cal.rule_threshold([0.10, 0.13, 0.12], "max-margin", 0.2) == pytest.approx(0.156)
    assert cal.rule_threshold([0.10, math.nan, 0.12], "max-margin", 0.0) == 0.12
    assert math.isnan(cal.rule_threshold([math.nan], "max-margin", 0.2))


def test_quantile_is_the_order_statistic_of_the_empirical_cdf():
    peaks = np.arange(1.0, 101.0)  # 1 .. 100
    # ⌈N (1 − P)⌉-th smallest: ⌈100 × 0.95⌉ = 95, ⌈100 × 0.955⌉ = 96
    assert cal.rule_threshold(peaks, "quantile", false_alarm_rate=0.05) == 95.0
    assert cal.rule_threshold(peaks, "quantile", false_alarm_rate=0.045) == 96.0
    # fewer than 1/P runs: the largest peak, never above it
    assert cal.rule_threshold(peaks[:20], "quantile", false_alarm_rate=0.01) == 20.0
    with pytest.raises(ValueError, match="false_alarm_rate"):
        cal.rule_threshold(peaks, "quantile", false_alarm_rate=1.0)
    with pytest.raises(ValueError, match="rule"):
        cal.rule_threshold(peaks, "median")  # type: ignore[arg-type]


def test_quantile_runs_needed_is_three_over_p():
    assert cal.quantile_runs_needed(0.01) == 300
    assert cal.quantile_runs_needed(0.001) == 3000
    assert cal.quantile_runs_needed(0.3) == 10


def test_a_quantile_rule_with_too_few_runs_warns(tmp_path, capsys):
    argv = ["thresholds", *SHORT, "--workers", "1", "--rule", "quantile"]
    assert main([*argv, "--false-alarm-rate", "0.1"]) == 0
    err = capsys.readouterr().err
    assert "formation-dfd thresholds: warning: 3 runs are too few" in err
    assert "3/P = 30 runs" in err


# ---------------------------------------------------------------------- seeds
def test_default_seeds_are_disjoint_from_the_false_alarm_checks():
    seeds = cal.calibration_seeds(5000)
    assert seeds[0] == cal.CALIBRATION_FIRST_SEED == 1_000_000
    assert not set(seeds) & set(cal.FALSE_ALARM_SEEDS)
    assert set(cal.FALSE_ALARM_SEEDS) == set(range(1000))
    assert seeds == list(range(1_000_000, 1_005_000))


def test_the_written_seeds_are_those_of_the_calibration(written):
    doc = _doc(written["1"])
    assert doc["seeds"]["first"] == 1_000_000 and doc["seeds"]["count"] == 3
    lines = (written["1"] / "peaks.csv").read_text().splitlines()
    assert lines[0] == "seed,watcher,watched,peak_rms_m"
    seeds = {int(line.split(",")[0]) for line in lines[1:]}
    assert seeds == {1_000_000, 1_000_001, 1_000_002}
    assert not seeds & set(range(1000))


def test_seeds_among_the_false_alarm_checks_are_flagged(capsys):
    assert main(["thresholds", *SHORT, "--workers", "1", "--first-seed", "998"]) == 0
    assert "include seeds of 0..999" in capsys.readouterr().err


# ---------------------------------------------------------------------- the flight
def test_calibration_flight_is_fault_free_and_watches_the_recovery_pairs(short_scenario):
    fault = {"vehicle": 2, "time": 150.0, "kind": "hardover", "motor": 1}
    sc = load_scenario("paper").override(n_vehicles=4, duration=200.0, faults=[fault])
    flight = cal.calibration_scenario(sc)
    d = flight.detection
    assert flight.faults == [] and flight.relinks == []
    assert d.enabled and not d.recovery
    assert min(d.threshold.values()) == cal.NO_ALARM_THRESHOLD_M
    assert d.watch == {"2": [1], "3": [2, 1], "4": [3, 2]}
    assert flight.record_interval == pytest.approx(cal.PEAK_SAMPLE_S)
    roles = cal.pair_roles(sc, flight)
    assert roles == {
        (2, 1): "followed",
        (3, 2): "followed",
        (3, 1): "recovery",
        (4, 3): "followed",
        (4, 2): "recovery",
    }


def test_peak_rms_is_a_pure_function_of_scenario_and_seed(short_scenario):
    flight = cal.calibration_scenario(short_scenario)
    a = cal.peak_rms(flight, 1_000_000)
    b = cal.peak_rms(flight, 1_000_000)
    c = cal.peak_rms(flight, 1_000_001)
    assert a == b and a != c
    assert set(a) == {(2, 1), (3, 2), (3, 1), (4, 3), (4, 2)}
    # Measured 0.12-0.16 m (30 s, 4 vehicles): above the cruise bias of the design (0.09 m),
    # below its analytic J_th (0.17 / 0.185 m); bounds at 0.05 and 0.3 m leave room.
    assert all(0.05 < v < 0.3 for v in a.values()), a


def test_peak_rms_leaves_out_the_warm_up(short_scenario):
    from formation_dfd.simulation.engine import simulate

    flight = cal.calibration_scenario(short_scenario)
    result = simulate(flight, seed=1_000_000)
    warmup = max(flight.detection.warmup, flight.detection.window)
    rms = np.max(result.traces.rms, axis=3)
    slot = list(result.traces.watched[-1, 2]).index(0)  # vehicle 3 watching 1 (0-based ids)
    after = result.time >= warmup + result.time[np.isfinite(rms[:, 2, slot])][0] - 1e-9
    assert cal.peak_rms(flight, 1_000_000)[(3, 1)] == np.nanmax(rms[after, 2, slot])
    assert not result.detection.alarms  # thresholds out of reach: nothing alarmed


@pytest.mark.slow
def test_spawned_processes_give_the_peaks_of_this_one(short_scenario):
    seeds = cal.calibration_seeds(3)
    here = cal.run_calibration(short_scenario, seeds, workers=1)
    away = cal.run_calibration(short_scenario, seeds, workers=2, parent_runs=False)
    assert here.spawned == 0 and away.spawned == 2
    assert here.runs_here == 3 and away.runs_here == 0  # every seed ran in a spawned process
    assert here.pairs == away.pairs
    assert np.array_equal(here.peaks, away.peaks)  # bit for bit
    calls = []
    shared = cal.run_calibration(
        short_scenario, seeds, workers=2, progress=lambda *a: calls.append(a), spawn_worth_s=0
    )
    assert shared.spawned == 2 and shared.runs_here >= 2  # two here to time a run
    assert np.array_equal(here.peaks, shared.peaks)
    assert [c[:2] for c in calls] == [(1, 3), (2, 3), (3, 3)]


# ---------------------------------------------------------------------- the folder
def test_both_paths_write_the_same_file(written):
    one, two = _doc(written["1"]), _doc(written["2"])
    assert one["pairs"] == two["pairs"]
    assert (written["1"] / "peaks.csv").read_text() == (written["2"] / "peaks.csv").read_text()


def test_the_file_loads_and_holds_what_the_brief_asks(written):
    from formation_dfd.simulation.detector_tables import build_detectors

    doc = _doc(written["2"])
    # paper evaluates by the GLR: its D_min is the step whose G reaches J_th by the horizon's
    # end, J_th / √E_M (docs/detection.md D14), E_M the energy of the class's signature.
    assert doc["peak"]["evaluation"] == "glr" and doc["peak"]["glr_horizon_s"] == 1.0
    paper = load_scenario("paper")
    tables = build_detectors(paper, paper.formation_graph())
    energy = {
        cls: float(np.sum(tables.glr_signature[int(tables.design_of[1, c])] ** 2))
        for c, cls in ((0, "leader"), (1, "followers"))
    }
    assert doc["format"] == THRESHOLDS_FORMAT
    assert doc["scenario"] == "paper" and doc["rule"] == "max-margin" and doc["margin"] == 0.2
    loaded = load_threshold_file(written["2"] / "thresholds.json")
    assert set(loaded) == {(2, 1), (3, 2), (3, 1), (4, 3), (4, 2)}
    design = doc["design"]
    for p in doc["pairs"]:
        assert loaded[(p["watcher"], p["watched"])] == p["threshold_m"]
        assert p["threshold_m"] == pytest.approx(1.2 * p["peak_max_m"], rel=1e-12)
        assert p["peak_mean_m"] <= p["peak_max_m"] and p["peak_std_m"] >= 0.0
        assert p["runs"] == 3
        sigma = design[p["class"]]["sigma_min_planar_s2"]
        assert p["min_detectable_fault_m_s2"] == pytest.approx(
            p["threshold_m"] / math.sqrt(energy[p["class"]])
        )
        assert p["analytic_min_detectable_fault_m_s2"] == pytest.approx(
            p["analytic_threshold_m"] / sigma
        )
        assert p["class"] == ("leader" if p["watched"] == 1 else "followers")
        # the paper's numbers are for watchers 3-9 of a follower (Sec. IV)
        assert (p["paper_threshold_m"] is not None) == (p["watcher"] >= 3 and p["watched"] > 1)
    assert {p["role"] for p in doc["pairs"]} == {"followed", "recovery"}
    assert (written["2"] / "thresholds.png").stat().st_size > 20_000


def test_a_scenario_naming_the_file_runs_with_its_thresholds(written, tmp_path):
    from formation_dfd.simulation.engine import simulate

    path = written["1"] / "thresholds.json"
    toml = tmp_path / "calibrated.toml"
    toml.write_text(
        f'name = "calibrated"\nn_vehicles = 4\nduration = 20.0\n[detection]\nenabled = true\n'
        f'evaluation = "glr"\nthresholds = {json.dumps(str(path))}\n',
        encoding="utf-8",
    )
    result = simulate(load_scenario(toml), seed=5)
    assert result.status == "complete"
    used = {
        (p["watcher"], p["watched"]): p["threshold_m"]
        for p in result.summary()["detection"]["thresholds"]["pairs"]
    }
    assert used == {k: v for k, v in load_threshold_file(path).items() if k in used}
    assert set(used) == {(2, 1), (3, 2), (4, 3)}


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seeds", "0"], "--seeds: 0 runs"),
        (["--margin", "-0.1"], "--margin: "),
        (["--margin", "nan"], "--margin: "),
        (["--rule", "quantile"], "--rule quantile needs --false-alarm-rate"),
        (["--rule", "run-gumbel"], "--rule run-gumbel needs --false-alarm-rate"),
        (["--rule", "run-gumbel", "--false-alarm-rate", "0", "--seeds", "9"], "strictly between"),
        (["--rule", "quantile", "--false-alarm-rate", "1.5"], "--false-alarm-rate: 1.5"),
        (["--false-alarm-rate", "0.01"], "--false-alarm-rate: only for --rule quantile"),
        (["--rule", "quantile", "--false-alarm-rate", "0.1", "--margin", "0.1"], "--margin"),
        (["--workers", "0"], "--workers: 0"),
        (["--first-seed", "-1"], "--first-seed: "),
        (["--first-seed", str(2**64 - 2)], "--first-seed: "),
        (["--duration", "-5"], "--duration: "),
        (["--vehicles", "0"], "invalid scenario paper"),
        (["--rule", "median"], "argument --rule: invalid choice"),
    ],
)
def test_bad_options_end_in_one_line_and_write_nothing(
    tmp_path, monkeypatch, capsys, extra, message
):
    monkeypatch.chdir(tmp_path)
    assert main(["thresholds", "paper", *extra, "--out", "out"]) == 2
    captured = capsys.readouterr()
    (line,) = captured.err.splitlines()
    assert line.startswith("formation-dfd thresholds: error: ") and message in line, line
    assert captured.out == "" and list(tmp_path.iterdir()) == []


def test_bad_scenarios_end_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["thresholds", "no-such"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("formation-dfd thresholds: error: no scenario 'no-such'")
    (tmp_path / "bad.toml").write_text("[detection]\ndesign = 'nowhere'\n")
    assert main(["thresholds", "bad.toml"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert "detection.design" in line
    (tmp_path / "a_file").write_text("mine")
    assert main(["thresholds", *SHORT, "--out", "a_file"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("formation-dfd thresholds: error: --out: a_file is a file")
    assert (tmp_path / "a_file").read_text() == "mine"


# ---------------------------------------------------------------------- Ctrl-C
def _session_pids(sid: int) -> list[int]:
    """Processes still alive in session ``sid`` (the command and anything it started)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if os.getsid(int(entry)) == sid:
                    out.append(int(entry))
            except OSError:
                pass
    return out


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_stops_every_process_in_one_line(tmp_path):
    cal.peak_rms(cal.calibration_scenario(load_scenario("paper").override(faults=[])), 1)  # cache
    env = {**os.environ, "PYTHONPATH": str(Path(formation_dfd.__file__).parents[1])}
    # 200 paper runs, about 25 s of work here: enough for the spawned processes (SPAWN_WORTH_S)
    argv = ["paper", "--seeds", "200", "--workers", "2", "--out", str(tmp_path / "out")]
    with subprocess.Popen(
        [sys.executable, "-m", "formation_dfd.cli", "thresholds", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        start_new_session=True,  # a terminal's Ctrl-C reaches the whole group: so does ours
    ) as p:
        deadline = time.monotonic() + 60
        while len(_session_pids(p.pid)) < 3:  # the command and its two spawned processes
            assert p.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(1.0)  # they are importing or running
        os.killpg(p.pid, signal.SIGINT)
        err = p.stderr.read().decode()
        assert p.wait(timeout=60) == 130
    lines = err.splitlines()
    assert lines[-1].startswith("formation-dfd thresholds: interrupted by SIGINT; stopped"), err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert list(tmp_path.iterdir()) == []
    deadline = time.monotonic() + 10
    while _session_pids(p.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _session_pids(p.pid) == []


@pytest.mark.slow
def test_the_campaigns_dask_engine_gives_the_peaks_of_this_process(short_scenario):
    # Issue 8: the calibration runs on the campaigns' engine (a local Dask cluster here, a
    # scheduler's address the same way); the peaks are the same numbers, seed by seed.
    seeds = [1_000_010, 1_000_011, 1_000_012]
    here = cal.run_calibration(short_scenario, seeds, workers=1)
    dask = cal.run_calibration(short_scenario, seeds, workers=2, scheduler="local")
    np.testing.assert_array_equal(here.peaks, dask.peaks)
    assert dask.pairs == here.pairs and dask.seeds == here.seeds
