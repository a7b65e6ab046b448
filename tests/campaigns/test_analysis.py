"""Campaign analysis (issue 8, item 4): rates, intervals, ROC and the analyze command.

The databases are written here with sqlite3, following the contract of
formation_dfd.campaigns.store (tables runs and run_faults), from synthetic rows whose counts
are known by construction; one test reads a store of format 1 (one fault per run).
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from pathlib import Path

import pytest
from scipy.stats import beta

from formation_dfd.campaigns.analysis import (
    CampaignError,
    clopper_pearson,
    load_campaign,
    summary_markdown,
)
from formation_dfd.cli import main
from formation_dfd.workflows.analyze import analyze_campaign as analyze

SCHEMA = """
CREATE TABLE campaign (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs (
  run_key TEXT PRIMARY KEY, params TEXT NOT NULL, status TEXT NOT NULL, error TEXT,
  wall_s REAL, software TEXT NOT NULL, finished_at TEXT NOT NULL, n_faults INTEGER NOT NULL,
  n_detected INTEGER, n_alarms INTEGER, n_false_alarms INTEGER, n_fault_free_alarms INTEGER,
  alarms TEXT, peaks TEXT, thresholds TEXT, envelope TEXT
);
CREATE TABLE run_faults (
  run_key TEXT NOT NULL, fault_index INTEGER NOT NULL, vehicle INTEGER NOT NULL,
  motor INTEGER NOT NULL, kind TEXT NOT NULL, size REAL, time REAL NOT NULL,
  detected INTEGER, detected_by INTEGER, delay_s REAL, PRIMARY KEY (run_key, fault_index)
);
"""
# Format 1: one fault per run, in columns of runs.
SCHEMA_1 = """
CREATE TABLE campaign (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs (
  run_key TEXT PRIMARY KEY, params TEXT NOT NULL, status TEXT NOT NULL, error TEXT,
  wall_s REAL, software TEXT NOT NULL, finished_at TEXT NOT NULL, faulty INTEGER,
  fault_kind TEXT, fault_size REAL, fault_time REAL, detected INTEGER, detected_by INTEGER,
  delay_s REAL, n_alarms INTEGER, n_false_alarms INTEGER, n_fault_free_alarms INTEGER,
  alarms TEXT, peaks TEXT, thresholds TEXT, envelope TEXT
);
"""
SCALES = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.4, 1.6, 1.8, 2.0, 2.5, 3.0)
PAIRS = ("2->1", "3->2", "4->3")  # a string of 4: 1 leads, 4 is watched by nobody
J_TH = 0.1  # m


def canonical(x) -> str:
    return json.dumps(x, sort_keys=True, separators=(",", ":"))


def params(seed: int, faults=(), recovery: bool = False) -> dict:
    return {
        "scenario": "paper",
        "seed": seed,
        "trajectory": "square",
        "n_vehicles": 4,
        "noise_scale": 1.0,
        "model_error": None,
        "threshold_scale": 1.0,
        "recovery": recovery,
        "faults": list(faults),
    }


def alarm(watcher: int, watched: int, t: float, cause: str) -> dict:
    return {"watcher": watcher, "watched": watched, "time_s": t, "axis": "x", "rms": 0.12,
            "threshold": J_TH, "cause": cause}  # fmt: skip


def write_db(folder: Path, rows: list[dict], fmt: int = 2) -> Path:
    """A campaign database of format ``fmt`` holding ``rows`` (dicts of column values; params
    as a dict; format 2: the run's faults under "faults", dicts of run_faults' columns)."""
    folder.mkdir(parents=True, exist_ok=True)
    con = sqlite3.connect(folder / "campaign.sqlite")
    con.execute("PRAGMA journal_mode=WAL")
    con.executescript(SCHEMA if fmt == 2 else SCHEMA_1)
    spec = canonical({"name": "test"})
    meta = {
        "format": f"formation-dfd campaign {fmt}",
        "spec": spec,
        "spec_hash": hashlib.sha256(spec.encode()).hexdigest(),
        "created": "2025-01-01T00:00:00",
        "software": "0.1.0",
    }
    con.executemany("INSERT INTO campaign VALUES (?, ?)", meta.items())
    for row in rows:
        row = dict(row)
        faults = row.pop("faults", [])
        p = canonical(row["params"])
        key = hashlib.sha256(p.encode()).hexdigest()[:20]
        full = {
            "run_key": key,
            "status": "complete",
            "software": "0.1.0",
            "finished_at": "2025-01-01T00:00:01",
            "wall_s": 0.5,
            **({"n_faults": len(faults)} if fmt == 2 else {}),
            **row,
            "params": p,
        }
        for i, f in enumerate(faults):
            con.execute(
                "INSERT INTO run_faults (run_key, fault_index, vehicle, motor, kind, size, time, "
                "detected, detected_by, delay_s) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                [key, i, f["vehicle"], 1, f["kind"], f.get("size"), f["time"],
                 f.get("detected"), f.get("detected_by"), f.get("delay_s")],
            )  # fmt: skip
        for key in ("alarms", "peaks", "thresholds", "envelope"):
            if full.get(key) is not None:
                full[key] = json.dumps(full[key])
        names = list(full)
        con.execute(
            f"INSERT INTO runs ({', '.join(names)}) VALUES ({', '.join('?' * len(names))})",
            [full[n] for n in names],
        )
    con.commit()
    con.close()
    return folder


def envelope(ratios: dict[str, float], crossings: dict[str, dict[float, float | None]]) -> dict:
    return {
        key: {
            "peak_ratio": ratios[key],
            "first_cross_s": {repr(s): crossings.get(key, {}).get(s) for s in SCALES},
        }
        for key in PAIRS
    }


def fault_free_row(i: int) -> dict:
    """Fault-free run i: peak ratio of 2->1 rises with i; known alarms (see KNOWN)."""
    ratios = {"2->1": 0.3 + 0.02 * i, "3->2": 0.5, "4->3": 0.45}
    alarms = []
    if i < 4:
        alarms.append(alarm(2, 1, 30.0, "fault_free"))
    if 2 <= i < 7:
        alarms += [alarm(3, 2, 40.0, "fault_free"), alarm(3, 2, 50.0, "fault_free")]
    if i == 10:
        alarms += [alarm(4, 3, 60.0, "secondary"), alarm(3, 2, 61.0, "secondary")]
    return {
        "params": params(i),
        "alarms": alarms,
        "peaks": {k: r * J_TH for k, r in ratios.items()},
        "thresholds": dict.fromkeys(PAIRS, J_TH),
        "envelope": envelope(ratios, {}),
        "n_alarms": len(alarms),
        "n_fault_free_alarms": sum(a["cause"] == "fault_free" for a in alarms),
    }


def faulty_row(i: int, kind: str, vehicle: int, size: float | None, detected: bool) -> dict:
    t_f = 40.0
    fault = {"vehicle": vehicle, "motor": 1, "time": t_f, "kind": kind,
             "effectiveness": 1.0 if size is None else size}  # fmt: skip
    scored = {"vehicle": vehicle, "kind": kind, "size": size, "time": t_f,
              "detected": int(detected), "detected_by": vehicle + 1 if detected else None,
              "delay_s": float(i + 1) if detected else None}  # fmt: skip
    watcher = f"{vehicle + 1}->{vehicle}"
    # The watcher crosses s·J_th later for a larger s: at t_f + (i + 1)·s s.
    cross = {s: t_f + (i + 1) * s for s in SCALES}
    alarms = [alarm(vehicle + 1, vehicle, t_f + i + 1.0, "detection")] if detected else []
    if i < 2 and kind == "hardover":
        alarms.append(alarm(2, 1, 10.0, "fault_free"))
    ratios = {"2->1": 0.4, "3->2": 0.4, "4->3": 0.4}
    return {
        "params": params(1000 + i, [fault]),
        "faults": [scored],
        "alarms": alarms,
        "peaks": {k: r * J_TH for k, r in ratios.items()},
        "thresholds": dict.fromkeys(PAIRS, J_TH),
        "envelope": envelope(ratios, {watcher: cross}),
    }


def synthetic_rows() -> list[dict]:
    rows = [fault_free_row(i) for i in range(40)]
    rows += [faulty_row(i, "hardover", 2, None, i < 8) for i in range(10)]
    rows += [faulty_row(i, "loss_of_effectiveness", 3, 0.5, i < 3) for i in range(10)]
    rows.append(
        {"params": params(99), "status": "failed", "error": "ValueError: boom", "alarms": None}
    )
    rows.append({"params": params(98), "status": "nan_value", "error": "state not finite"})
    return rows


@pytest.fixture(scope="module")
def campaign(tmp_path_factory) -> Path:
    return write_db(tmp_path_factory.mktemp("campaign") / "c", synthetic_rows())


@pytest.fixture(scope="module")
def doc(campaign) -> dict:
    return analyze(campaign, write=False)


# ---------------------------------------------------------------------- intervals
@pytest.mark.parametrize(("k", "n"), [(0, 1), (3, 10), (7, 40), (40, 40), (12, 2500)])
def test_clopper_pearson_is_the_exact_interval(k, n):
    # From the definition (quantiles of the beta distribution), not the SciPy call it wraps;
    # the two agree to ~1e-11 relative (beta.ppf and binomtest's root-finding).
    low, high = clopper_pearson(k, n)
    want_low = 0.0 if k == 0 else beta.ppf(0.025, k, n - k + 1)
    want_high = 1.0 if k == n else beta.ppf(0.975, k + 1, n - k)
    assert low == pytest.approx(want_low, rel=1e-9, abs=1e-15)
    assert high == pytest.approx(want_high, rel=1e-9, abs=1e-15)
    if k == n:  # closed form: the lower end solves p^n = 0.025
        assert low == pytest.approx(0.025 ** (1 / n), rel=1e-9)


@pytest.mark.parametrize("n", [1, 10, 368, 1000])
def test_zero_of_n_has_the_closed_form_upper_bound(n):
    low, high = clopper_pearson(0, n)
    assert low == 0.0
    # Beta quantile versus the closed form: agree to rounding (1e-12 relative, measured ~1e-15).
    assert high == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-12)


# ---------------------------------------------------------------------- rates
def test_false_alarm_rates_have_the_known_counts(doc):
    free, faulty = doc["false_alarms"]
    assert free["population"] == "fault_free_runs" and free["runs"] == 40
    assert free["per_run"]["k"] == 7 and free["per_run"]["n"] == 40  # runs 0..6
    assert (free["per_watcher"]["2"]["k"], free["per_watcher"]["2"]["n"]) == (4, 40)
    assert (free["per_watcher"]["3"]["k"], free["per_watcher"]["3"]["n"]) == (5, 40)
    assert free["per_watcher"]["4"]["k"] == 0
    assert free["fault_free_alarms"] == 4 + 2 * 5
    # Secondary alarms apart: one run, two alarms, not in the rates.
    assert free["secondary"]["runs"]["k"] == 1 and free["secondary"]["alarms"] == 2
    low, high = clopper_pearson(7, 40)
    assert (free["per_run"]["low"], free["per_run"]["high"]) == (low, high)
    assert faulty["population"] == "faulty_runs" and faulty["runs"] == 20
    assert faulty["per_run"]["k"] == 2 and faulty["per_watcher"]["2"]["k"] == 2


def test_detection_probability_and_delays(doc):
    rows = {(d["kind"], d["size"], d["vehicle"]): d for d in doc["detection"]}
    hard = rows[("hardover", None, None)]
    assert (hard["detected"]["k"], hard["detected"]["n"]) == (8, 10)
    # Delays 1..8 s: median 4.5, 90 % quantile (linear) 7.3, worst 8; the median's interval
    # is the widest pair, ranks 1 and 8 (P(B <= 0) = 1/256 <= 2.5 % < P(B <= 1) = 9/256).
    assert hard["delay_s"] == {
        "n": 8,
        "median": 4.5,
        "median_low": 1.0,
        "median_high": 8.0,
        "p90": pytest.approx(7.3),
        "worst": 8.0,
    }
    assert rows[("hardover", None, 2)]["detected"]["k"] == 8
    loe = rows[("loss_of_effectiveness", 0.5, 3)]
    assert (loe["detected"]["k"], loe["delay_s"]["worst"]) == (3, 3.0)


def test_failed_runs_are_counted_and_listed(doc):
    assert doc["runs"] == {
        "total": 62,
        "analysed": 60,
        "by_status": {"complete": 60, "failed": 1, "nan_value": 1},
    }
    listed = {(r["status"], r["params"]["seed"], r["error"]) for r in doc["not_analysed"]}
    assert listed == {("failed", 99, "ValueError: boom"), ("nan_value", 98, "state not finite")}


# ---------------------------------------------------------------------- ROC
def test_roc_is_monotone_and_equals_direct_counts(doc, campaign):
    (roc,) = doc["roc"]
    assert roc["scales"] == list(SCALES)
    _, runs = load_campaign(campaign)
    complete = [r for r in runs if r.status == "complete"]
    for i, s in enumerate(SCALES):
        direct = sum(max(e["peak_ratio"] for e in r.envelope.values()) >= s for r in complete)
        assert roc["false_alarm"][i]["k"] == direct and roc["false_alarm"][i]["n"] == 60
        # Hardover run i crosses at (i + 1)·s after t_f: detected within 5 s when (i+1)s <= 5.
        hard = sum((i_run + 1) * s <= 5.0 for i_run in range(10))
        assert roc["detection"]["hardover"][i]["k"] == hard
    for curve in [roc["false_alarm"], *roc["detection"].values()]:
        ks = [p["k"] for p in curve]
        assert ks == sorted(ks, reverse=True)


def test_the_chosen_scale_meets_the_target(campaign):
    for target in (0.01, 0.05, 0.2):
        (roc,) = analyze(campaign, target_rate=target, write=False)["roc"]
        chosen = roc["chosen"]
        i = roc["scales"].index(chosen["scale"])
        assert roc["false_alarm"][i]["rate"] <= target
        assert i == 0 or roc["false_alarm"][i - 1]["rate"] > target  # the smallest that does
        assert chosen["false_alarm"] == roc["false_alarm"][i]
        # Any scale above the continuous one meets it on these runs.
        _, runs = load_campaign(campaign)
        ratios = [max(e["peak_ratio"] for e in r.envelope.values()) for r in runs if r.envelope]
        above = sum(m >= chosen["continuous_scale"] * (1 + 1e-12) for m in ratios)
        assert above <= target * len(ratios)
    # 60 runs are too few for an upper bound of 1 %: 0 of n needs n >= 368.
    assert (
        analyze(campaign, target_rate=0.01, write=False)["roc"][0]["chosen"]["confident_scale"]
        is None
    )


# ---------------------------------------------------------------------- simultaneous faults
def simultaneous_rows() -> list[dict]:
    """10 runs with vehicles 2 (t_f 40 s) and 3 (t_f 50 s) failing in each, and 10 fault-free
    runs; noise_scale 2 (another condition than the synthetic rows'). Known by construction:
    2 detected in runs 0..5 (delay i + 1 s; its watcher 3 crosses s·J_th at 40 + (i + 1)·s),
    3 in every run (delay 0.5 s; 4 crosses at 50 + 0.5·s)."""
    rows = []
    for i in range(10):
        faults = [
            {"vehicle": v, "motor": 1, "time": t, "kind": "hardover", "effectiveness": 1.0}
            for v, t in ((2, 40.0), (3, 50.0))
        ]
        scored = [
            {"vehicle": 2, "kind": "hardover", "time": 40.0, "detected": int(i < 6),
             "detected_by": 3 if i < 6 else None, "delay_s": float(i + 1) if i < 6 else None},
            {"vehicle": 3, "kind": "hardover", "time": 50.0, "detected": 1, "detected_by": 4,
             "delay_s": 0.5},
        ]  # fmt: skip
        ratios = {"2->1": 0.4, "3->2": 0.4, "4->3": 0.4}
        cross = {
            "3->2": {s: 40.0 + (i + 1) * s for s in SCALES},
            "4->3": {s: 50.0 + 0.5 * s for s in SCALES},
        }
        rows.append(
            {
                "params": {**params(2000 + i, faults), "noise_scale": 2.0},
                "faults": scored,
                "alarms": [],
                "peaks": {k: r * J_TH for k, r in ratios.items()},
                "thresholds": dict.fromkeys(PAIRS, J_TH),
                "envelope": envelope(ratios, cross),
            }
        )
    for i in range(10):
        row = fault_free_row(20 + i)
        rows.append({**row, "params": {**row["params"], "noise_scale": 2.0}, "alarms": []})
    return rows


def test_simultaneous_faults_count_each_fault_on_its_own(tmp_path, capsys):
    folder = write_db(tmp_path / "c", simultaneous_rows())
    doc = analyze(folder, write=False)
    (cid,) = {c["id"] for c in doc["conditions"]}
    assert doc["simultaneous"] == [{"condition": cid, "vehicles": [2, 3], "runs": 10}]
    rows = {(d["faults_in_run"], d["vehicle"]): d for d in doc["detection"]}
    assert set(rows) == {(2, None), (2, 2), (2, 3)}
    pooled, two, three = rows[(2, None)], rows[(2, 2)], rows[(2, 3)]
    assert (pooled["detected"]["k"], pooled["detected"]["n"]) == (16, 20)  # 6 + 10 faults
    assert (two["detected"]["k"], two["detected"]["n"], two["together"]) == (6, 10, [3])
    assert two["delay_s"] == {
        "n": 6,
        "median": 3.5,
        "median_low": 1.0,  # ranks 1 and 6: P(B <= 0) = 1/64 <= 2.5 %
        "median_high": 6.0,
        "p90": pytest.approx(5.5),
        "worst": 6.0,
    }
    assert (three["detected"]["k"], three["together"], three["delay_s"]["worst"]) == (10, [2], 0.5)
    (roc,) = doc["roc"]
    assert (roc["runs"], roc["fault_free_runs"], roc["faults"]) == (20, 10, 20)
    for i, s in enumerate(SCALES):
        # Each fault against its own t_f: 3 crosses 0.5·s after 50 s, always within 5 s (it
        # would never be, counted from 2's t_f of 40 s).
        expected = sum((run + 1) * s <= 5.0 for run in range(10)) + 10
        assert roc["detection"]["hardover"][i]["k"] == expected
        assert roc["detection"]["hardover"][i]["n"] == 20
    summary = summary_markdown(doc)
    assert "vehicles 2 and 3 failed in the same run, in 10 runs" in summary
    assert "| 2 | with 3 (simultaneous) | 6/10 = 60 %" in summary
    assert "| all | 2 faults (simultaneous) | 16/20 = 80 %" in summary
    assert main(["analyze", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "hardover on 2 (with 3, simultaneous): detected 6/10 = 60 %" in out
    assert "hardover on 3 (with 2, simultaneous): detected 10/10 = 100 %" in out


def test_a_store_of_format_1_reads_as_one_fault_per_run(tmp_path, doc):
    """Format 1 kept a run's one fault in columns of runs: the same analysis."""
    legacy = []
    for row in synthetic_rows():
        row = dict(row)
        (fault,) = row.pop("faults", [None])
        p = dict(row["params"])
        p["fault"] = (p.pop("faults") or [None])[0]
        if fault is not None:
            row.update(
                faulty=fault["vehicle"], fault_kind=fault["kind"], fault_size=fault["size"],
                fault_time=fault["time"], detected=fault["detected"],
                detected_by=fault["detected_by"], delay_s=fault["delay_s"],
            )  # fmt: skip
        legacy.append({**row, "params": p})
    old = analyze(write_db(tmp_path / "c1", legacy, fmt=1), write=False)
    for key in ("false_alarms", "detection", "roc", "runs", "simultaneous"):
        assert old[key] == doc[key], key


# ---------------------------------------------------------------------- refusals and the CLI
def test_bad_folders_are_refused_in_one_line(tmp_path):
    with pytest.raises(CampaignError, match="no such folder"):
        load_campaign(tmp_path / "missing")
    with pytest.raises(CampaignError, match=r"holds no campaign\.sqlite"):
        load_campaign(tmp_path)
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "campaign.sqlite").write_text("not a database")
    with pytest.raises(CampaignError, match="is not an SQLite database"):
        load_campaign(tmp_path / "x")
    other = tmp_path / "y"
    other.mkdir()
    con = sqlite3.connect(other / "campaign.sqlite")
    con.execute("CREATE TABLE campaign (key TEXT PRIMARY KEY, value TEXT NOT NULL)")
    con.execute("INSERT INTO campaign VALUES ('format', 'something else 9')")
    con.commit()
    con.close()
    with pytest.raises(CampaignError, match="format 'something else 9'"):
        load_campaign(other)


def test_cli_errs_in_one_voice(tmp_path, capsys):
    assert main(["analyze", str(tmp_path)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("formation-dfd analyze: error: ") and "campaign.sqlite" in line
    assert main(["analyze", str(tmp_path), "--target-rate", "1.5"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("formation-dfd analyze: error: --target-rate")
    assert list(tmp_path.iterdir()) == []


def test_cli_writes_the_analysis_folder(tmp_path, capsys):
    folder = write_db(tmp_path / "c", synthetic_rows())
    assert main(["analyze", str(folder), "--target-rate", "0.05"]) == 0
    out = folder / "analysis"
    names = {p.name for p in out.iterdir()}
    assert {"summary.md", "analysis.json", "roc.png", "peak_ratios.png", "delays.png",
            "detection_vs_size.png"} <= names  # fmt: skip
    doc = json.loads((out / "analysis.json").read_text())
    assert doc["options"]["target_rate"] == 0.05
    summary = (out / "summary.md").read_text()
    assert "| failed |" in summary
    assert "ValueError: boom" in summary and "Threshold for a false-alarm rate of 5 %" in summary
    assert "fault-free runs: false alarm per run 7/40" in capsys.readouterr().out
    # Again: the earlier analysis is replaced whole.
    assert main(["analyze", str(folder)]) == 0
    assert json.loads((out / "analysis.json").read_text())["options"]["target_rate"] == 0.01
    assert doc["roc"][0]["chosen"]["scale"] is not None


def test_detections_within_10_s_and_by_the_plan_channel(tmp_path):
    # Four motor-offs on 3 (t_f = 100 s), found by 4: at +2 s by the plan channel, at +3 s by
    # the residue, at +12 s by the plan channel (found, not within 10 s), and never.
    found = [(2.0, "plan"), (3.0, "acceleration"), (12.0, "plan"), None]
    rows = []
    for seed, hit in enumerate(found):
        fault = {"vehicle": 3, "kind": "motor_off", "time": 100.0}
        alarms = []
        if hit is not None:
            delay, channel = hit
            alarms = [{**alarm(4, 3, 100.0 + delay, "detection"), "channel": channel}]
            fault |= {"detected": 1, "detected_by": 4, "delay_s": delay}
        else:
            fault |= {"detected": 0}
        rows.append(
            {"params": params(seed, [fault]), "faults": [fault], "alarms": alarms,
             "n_detected": int(hit is not None)}
        )  # fmt: skip
    doc = analyze(write_db(tmp_path / "c", rows), write=False)
    (pooled,) = [d for d in doc["detection"] if d["vehicle"] is None]
    assert (pooled["detected"]["k"], pooled["detected"]["n"]) == (3, 4)
    assert (pooled["detected_within"]["k"], pooled["detected_within_s"]) == (2, 10.0)
    assert pooled["by_plan_channel"] == 2
    assert "| 3/4 = 75 % [19.4, 99.4] % | 2/4 = 50 %" in summary_markdown(doc)


def test_median_interval_is_the_narrowest_symmetric_pair_of_ranks_that_covers():
    from math import comb

    from formation_dfd.campaigns.analysis import median_interval

    def coverage(n, rank):
        # P(rank <= B <= n - rank), B ~ Binomial(n, 1/2): [x_(rank), x_(n+1-rank)] holds the
        # median when at least `rank` values fall below it and at least `rank` above.
        return sum(comb(n, k) for k in range(rank, n - rank + 1)) / 2**n

    for n in range(1, 201):
        got = median_interval([float(k) for k in range(1, n + 1)])  # x_(r) = r
        if got is None:
            assert coverage(n, 1) < 0.95, n  # no pair of ranks covers at 95 %
            continue
        low, high = got
        rank = int(low)
        assert high == n + 1 - rank, n  # symmetric
        assert coverage(n, rank) >= 0.95, n
        assert rank + 1 > n + 1 - (rank + 1) or coverage(n, rank + 1) < 0.95, n  # narrowest
    # The sweep's 160 hardovers (docs/detection.md §4): ranks 68 and 93.
    assert median_interval([float(k) for k in range(1, 161)]) == (68.0, 93.0)


def test_the_delay_table_gives_the_medians_interval():
    from formation_dfd.campaigns.analysis import delay_quantiles

    q = delay_quantiles([0.5 + 0.01 * k for k in range(40)] + [None, float("inf")])
    assert q["n"] == 40
    assert (q["median_low"], q["median_high"]) == pytest.approx((0.63, 0.76))  # ranks 14, 27
    assert delay_quantiles([1.0, 2.0])["median_low"] is None
