"""The runner on real Dask clusters: a LocalCluster, a real scheduler and workers, signals.

Subprocesses run in sessions of their own and are killed as a group at the end of each test
(the local cluster's workers of a campaign killed by SIGKILL exit by themselves soon after,
the group kill makes sure).
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

import formation_dfd
from formation_dfd.campaigns.runner import run_campaign
from formation_dfd.campaigns.spec import load_campaign, run_key, runs
from formation_dfd.campaigns.store import DB_NAME, ENVELOPE_SCALES, PARQUET_NAME
from formation_dfd.campaigns.worker import run_batch, run_one

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals")

ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join(
        [str(Path(formation_dfd.__file__).parents[1]), os.environ.get("PYTHONPATH", "")]
    ),
}
# The analysis at the end is the analysis tests' business: skipped here.
CLI = [sys.executable, "-m", "formation_dfd.cli", "campaign", "--no-analysis"]


def _recorded(out: Path) -> list[tuple]:
    path = out / DB_NAME
    if not path.exists():
        return []
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)
        try:
            return db.execute(
                "SELECT run_key, finished_at, wall_s, status FROM runs ORDER BY rowid"
            ).fetchall()
        finally:
            db.close()
    except sqlite3.OperationalError:  # the tables are not there yet
        return []


def _wait_for_rows(out: Path, n: int, process: subprocess.Popen, timeout: float = 60) -> int:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = len(_recorded(out))
        if got >= n:
            return got
        assert process.poll() is None, process.communicate()
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} runs recorded after {timeout} s")


def _kill_group(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    process.wait(timeout=30)


@pytest.fixture(scope="module", autouse=True)
def _warm_cache():
    """Compile (or load) the loop in this process first: the subprocesses then load it."""
    run_one(runs(load_campaign("smoke"))[0])


def test_worker_rows(tmp_path, write_campaign):
    spec = load_campaign(write_campaign(tmp_path, seeds=1))
    rows = run_batch(runs(spec))
    assert [r["run_key"] for r in rows] == [run_key(p) for p in runs(spec)]
    hard, off, free = rows
    assert [f["kind"] for f in off["faults"]] == ["motor_off"] and off["status"] == "complete"
    (fault,) = hard["faults"]
    assert hard["status"] == "complete" and hard["n_faults"] == 1
    assert (fault["fault_index"], fault["vehicle"], fault["time"]) == (0, 2, 15.0)
    assert fault["size"] is None  # a hardover has no size
    # Measured on this scenario: 3 detects the hardover of 2 within 2 s.
    assert fault["detected"] == 1 and fault["detected_by"] == 3 and 0 < fault["delay_s"] < 5.0
    assert hard["n_detected"] == 1
    assert free["faults"] == [] and free["n_faults"] == 0 and free["n_detected"] == 0
    assert set(free["peaks"]) == {"2->1", "3->2", "4->3"} == set(free["envelope"])
    for key, peak in free["peaks"].items():
        env = free["envelope"][key]
        assert env["peak_ratio"] == pytest.approx(peak / free["thresholds"][key])
        assert set(env["first_cross_s"]) == {str(s) for s in ENVELOPE_SCALES}
        assert all(v is None for v in env["first_cross_s"].values())  # no fault: no "after"
    cross = hard["envelope"]["3->2"]["first_cross_s"]
    assert cross["1.0"] is not None and 15.0 <= cross["1.0"] <= 15.0 + fault["delay_s"] + 0.1
    assert all(
        a["cause"] in ("detection", "fault_free", "secondary", "faulty_watcher")
        for a in hard["alarms"]
    )
    assert hard["n_alarms"] == len(hard["alarms"])


SEVEN = 7  # vehicles: 6 is watched by 7 in the string


def test_simultaneous_faults_are_stored_and_scored_each_on_its_own(tmp_path, short_scenario):
    """Hardovers on 2 and 6 in the same run: two fault rows in the store, both detected, each
    delay that of detection_summary of the same flight flown directly (the scenario written
    as a file with its two faults, simulated by the engine: not through the campaign's
    flight_scenario or worker)."""
    from formation_dfd.campaigns.spec import spec_from_dict
    from formation_dfd.results.detection import detection_summary
    from formation_dfd.scenarios.schema import load_scenario
    from formation_dfd.simulation.engine import simulate

    short = short_scenario.replace("n_vehicles = 4", f"n_vehicles = {SEVEN}")
    (tmp_path / "short7.toml").write_text(short)
    spec = spec_from_dict(
        {
            "name": "sets",
            "scenario": "short7.toml",
            "seeds": {"count": 2, "first_seed": 5},
            "faulty": [[6, 2]],
            "fault_time": [15.0],
            "fault_kind": ["hardover"],
        },
        source="sets",
        base_dir=tmp_path,
    )
    out = tmp_path / "out"
    outcome = run_campaign(spec, out, workers=1)
    assert (outcome.recorded, outcome.failed) == (2, 0)
    db = sqlite3.connect(out / DB_NAME)
    stored = db.execute(
        "SELECT r.params, f.fault_index, f.vehicle, f.motor, f.kind, f.time, f.detected, "
        "f.detected_by, f.delay_s, r.n_faults, r.n_detected FROM run_faults f "
        "JOIN runs r USING (run_key) ORDER BY f.run_key, f.fault_index"
    ).fetchall()
    db.close()
    assert len(stored) == 4  # 2 runs x 2 faults
    direct_file = tmp_path / "direct.toml"
    direct_file.write_text(
        short
        + "".join(
            f'[[faults]]\nvehicle = {v}\nmotor = 1\ntime = 15.0\nkind = "hardover"\n'
            for v in (2, 6)
        )
    )
    direct = load_scenario(direct_file)
    for params, index, vehicle, motor, kind, t_f, detected, by, delay, n, n_det in stored:
        assert (index, vehicle) == ((0, 2) if index == 0 else (1, 6))
        assert (motor, kind, t_f, n, n_det) == (1, "hardover", 15.0, 2, 2)
        summary = detection_summary(simulate(direct, seed=json.loads(params)["seed"]))
        expected = summary["detections"][str(vehicle)]
        # The same flight, the same floats: equal, not close.
        assert (detected, by, delay) == (1, expected["detected_by"], expected["delay_s"])
        assert by == vehicle + 1 and 0 < delay < 5.0  # each watched by the vehicle behind it
    # Each faulty vehicle's watcher crosses J_th after that vehicle's own t_f and by its alarm.
    db = sqlite3.connect(out / DB_NAME)
    envelopes = [json.loads(e) for (e,) in db.execute("SELECT envelope FROM runs")]
    db.close()
    for envelope in envelopes:
        for pair in ("3->2", "7->6"):
            assert 15.0 <= envelope[pair]["first_cross_s"]["1.0"] <= 15.0 + 5.0


def test_failed_and_non_finite_runs_are_rows(tmp_path):
    stiff = tmp_path / "stiff.toml"
    stiff.write_text("duration = 10.0\n[vehicle]\ninertia_pitch = 1e-6\n")
    base = runs(load_campaign("smoke"))[-1]
    nan_row = run_one({**base, "scenario": str(stiff)})
    assert nan_row["status"] == "nan_value" and "stopped being finite" in nan_row["error"]
    failed = run_one({**base, "scenario": str(tmp_path / "gone.toml")})
    assert failed["status"] == "failed" and failed["error"].startswith("ScenarioError: ")
    assert "\n" not in failed["error"]


@pytest.mark.slow
def test_local_cluster_runs_and_resumes(tmp_path, write_campaign):
    spec = load_campaign(write_campaign(tmp_path, seeds=4))
    seen = []
    first = run_campaign(
        spec, tmp_path / "out", workers=2, batch=2, progress=lambda *a: seen.append(a)
    )
    assert (first.total, first.recorded, first.skipped, first.lost) == (12, 12, 0, 0)
    assert first.workers == 2 and seen[-1][0] == 12 and (tmp_path / "out" / PARQUET_NAME).exists()
    again = run_campaign(spec, tmp_path / "out", workers=2)
    assert (again.recorded, again.skipped, again.workers) == (0, 12, 0)
    assert len(_recorded(tmp_path / "out")) == 12


def test_a_changed_spec_is_refused(tmp_path, write_campaign, capsys):
    from formation_dfd.cli import main

    spec = write_campaign(tmp_path, seeds=1)
    argv = ["campaign", "--no-analysis", str(spec), "--out", str(tmp_path / "o")]
    assert main([*argv, "--workers", "1"]) == 0
    assert main([*argv, "--seeds", "1"]) == 0  # the same runs: the same campaign
    write_campaign(tmp_path, seeds=2)
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds another campaign" in err[0] and "another DIR" in err[0]


@pytest.mark.slow
@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGKILL, -9)])
def test_killed_campaign_resumes(tmp_path, write_campaign, signum, status):
    spec = write_campaign(tmp_path, seeds=80)  # 240 runs of ~15 ms
    out = tmp_path / "out"
    argv = [*CLI, str(spec), "--out", str(out), "--workers", "2", "--batch", "2"]
    process = subprocess.Popen(
        argv, env=ENV, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        _wait_for_rows(out, 10, process)
        process.send_signal(signum)
        _, err = process.communicate(timeout=60)
    finally:
        _kill_group(process)
    assert process.returncode == status, err
    if signum == signal.SIGINT:
        assert (
            err.strip()
            .splitlines()[-1]
            .startswith("formation-dfd campaign: interrupted by SIGINT; stopped")
        ), err
        assert "Traceback" not in err
    before = _recorded(out)
    assert 10 <= len(before) < 240
    done = subprocess.run(
        argv, env=ENV, capture_output=True, text=True, timeout=120, start_new_session=True
    )
    assert done.returncode == 0, done.stderr
    after = _recorded(out)
    keys = [r[0] for r in after]
    assert len(keys) == len(set(keys)) == 240
    assert set(keys) == {run_key(p) for p in runs(load_campaign(spec))}
    assert after[: len(before)] == before  # the runs recorded first were not redone


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """A real ``dask scheduler`` and two ``dask worker`` processes on loopback (port 0: a
    random free one, read back from the scheduler file)."""
    folder = tmp_path_factory.mktemp("dask")
    sched_file = folder / "scheduler.json"
    common = {
        "env": ENV,
        "cwd": folder,
        "start_new_session": True,
        "stdout": subprocess.DEVNULL,
        "stderr": subprocess.DEVNULL,
    }
    procs = [
        subprocess.Popen(
            [
                "dask",
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ],
            **common,
        )
    ]
    try:
        end = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < end:
            time.sleep(0.1)
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        "dask",
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--memory-limit",
                        "0",
                        "--host",
                        "127.0.0.1",
                    ],
                    **common,
                )
            )
        # Both workers registered before any test counts them: a campaign started first saw
        # one (a clean-clone CI run, 2026-12-22: "on 1 workers").
        _worker_pids(address)
        yield address
    finally:
        for p in reversed(procs):
            _kill_group(p)


def _worker_pids(address: str) -> dict[str, int]:
    """The worker processes' pids, asked through a client of our own."""
    from formation_dfd.campaigns.runner import _quiet_dask

    with _quiet_dask():
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
            return client.run(os.getpid)


@pytest.mark.slow
def test_real_scheduler_and_workers(tmp_path, write_campaign, dask_cluster):
    spec = write_campaign(tmp_path, seeds=4)
    out = tmp_path / "out"
    done = subprocess.run(
        [*CLI, str(spec), "--out", str(out), "--scheduler", dask_cluster],
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "on 2 workers" in done.stderr
    assert len(_recorded(out)) == 12
    assert {r[3] for r in _recorded(out)} == {"complete"}


@pytest.mark.slow
def test_a_killed_worker_loses_no_run(tmp_path, write_campaign, dask_cluster):
    pids = _worker_pids(dask_cluster)
    spec = write_campaign(tmp_path, seeds=80)
    out = tmp_path / "out"
    argv = [*CLI, str(spec), "--out", str(out), "--scheduler", dask_cluster, "--batch", "4"]
    process = subprocess.Popen(
        argv, env=ENV, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        _wait_for_rows(out, 20, process)
        os.kill(next(iter(pids.values())), signal.SIGKILL)  # its nanny starts another
        _, err = process.communicate(timeout=120)
    finally:
        _kill_group(process)
    assert process.returncode == 0, err
    keys = [r[0] for r in _recorded(out)]
    assert len(keys) == len(set(keys)) == 240
    assert set(_worker_pids(dask_cluster).values()) != set(pids.values())  # one was replaced
