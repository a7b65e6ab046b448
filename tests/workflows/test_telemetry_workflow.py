"""The workflow on flight logs: identify, design, thresholds, detect, on our simulator's runs.

Telemetry is made from our own runs (their traces.nc, navigation estimates as the gps rows,
measured relative positions): fault-free printed-law runs with ideal sensors for the ground
truth of the identification, fault-free runs of ``paper`` as flown (Table 1's noise) for the
thresholds, held-out fault-free runs and a hardover for the detection.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from formation_dfd.cli import main
from formation_dfd.identification.fleet import identification_scenario, identify_fleet
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation.engine import simulate
from formation_dfd.workflows.detect import detect_telemetry
from formation_dfd.workflows.identify import identify_telemetry
from formation_dfd.workflows.telemetry_thresholds import calibrate_from_telemetry

FORMATION = 'follows = { "2" = 1, "3" = 2 }\n[slot]\nspacing = 1.0\nangle = 0.0\n'
# The formation with the plan its runs flew (paper's 100 m square at 1 m/s) and the plan channel
# armed at 5 s (these flights last 40 s).
ON_THE_SQUARE = (
    FORMATION
    + "[plan]\nkind = 'square'\nside = 100.0\nspeed = 1.0\n[detection]\nplan_armed = 5.0\n"
)


def flight(folder, duration, seed, faults=(), ideal=False, feedforward=None, record=0.01):
    """A run of three vehicles of ``paper`` saved as a results folder; its result."""
    scenario = load_scenario("paper").override(
        n_vehicles=3,
        duration=duration,
        record_interval=record,
        faults=list(faults),
        relinks=[],
        detection={"enabled": False},
    )
    if feedforward is not None:
        scenario = identification_scenario(scenario, feedforward=feedforward, ideal=ideal)
        if faults:
            scenario = scenario.override(faults=list(faults))
    run = simulate(scenario, seed=seed)
    run.save(folder)
    return run


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("logs")
    (root / "formation.toml").write_text(FORMATION)
    out = {"formation": root / "formation.toml", "root": root}
    out["printed"] = flight(root / "printed", 60.0, 1, ideal=True, feedforward="none", record=0.05)
    out["calibration"] = [root / f"cal{k}" for k in range(3)]
    for k, folder in enumerate(out["calibration"]):
        flight(folder, 40.0, 100 + k)
    out["held_out"] = [root / f"held{k}" for k in range(2)]
    for k, folder in enumerate(out["held_out"]):
        flight(folder, 40.0, 200 + k)
    hardover = [{"vehicle": 2, "time": 20.0, "kind": "hardover", "motor": 1}]
    flight(root / "hardover", 30.0, 300, faults=hardover)
    out["hardover"] = root / "hardover"
    return out


def test_identify_on_telemetry_of_our_runs_gives_the_simulators_fit(logs, tmp_path):
    run = logs["printed"]
    truth = identify_fleet(run)  # the simulator's own fit: true target and state as recorded
    out = tmp_path / "identified"
    payload = identify_telemetry([logs["root"] / "printed"], logs["formation"], out)
    for f in payload["vehicles"]:
        ref = truth[f["vehicle"] - 1]
        # The log's fit differs from the simulator's in what it can know: the course
        # differenced from positions (the loop's is its estimator's velocity), the initial
        # velocity fitted (the loop's is recorded), the input formed from the relative
        # measurement held at 0.02 s on a 0.05 s grid (the loop's from true positions). On
        # these runs that moves ω and ξ by 0.1-1.4 %; 3 % holds it with room, while a wrong
        # slot (3 m) sends them to the search bounds (the next test).
        assert f["omega"] == pytest.approx(ref.omega, rel=0.03)
        assert f["xi"] == pytest.approx(ref.xi, rel=0.03)
        assert f["r2_tracking"] > 0.999 and not f["at_bound"] and f["in_polytope"]
    assert [f["vehicle"] for f in payload["vehicles"]] == [2, 3] and not payload["warnings"]
    box = payload["polytope"]
    assert box["omega"][0] < min(f["omega"] for f in payload["vehicles"]) < box["omega"][1]
    text = (out / "polytope.toml").read_text()
    from formation_dfd.synthesis.polytope import load_polytope

    poly = load_polytope(out / "polytope.toml")  # what design --polytope DIR reads
    assert poly.omega_range == pytest.approx(box["omega"]) and "identified" in text
    assert json.loads((out / "identification.json").read_text())["source"] == "telemetry"
    assert (out / "identification.png").stat().st_size > 10_000


def test_a_wrong_slot_is_refused_not_fitted(logs, tmp_path):
    # 3 m instead of 1 m: Eq. (1) no longer explains the tracking error, the fits run to the
    # search bounds, and identify says so in one line instead of writing a polytope
    from formation_dfd.errors import DesignError

    wrong = tmp_path / "wrong.toml"
    wrong.write_text('follows = { "2" = 1, "3" = 2 }\n[slot]\nspacing = 3.0\n')
    with pytest.raises(DesignError, match="no follower's fit determines") as refused:
        identify_telemetry([logs["root"] / "printed"], wrong, tmp_path / "out")
    assert "search bound" in str(refused.value) and not (tmp_path / "out").exists()


def test_thresholds_from_fault_free_flights_hold_on_others_and_catch_a_hardover(logs, tmp_path):
    out = tmp_path / "thresholds"
    done = calibrate_from_telemetry(
        logs["calibration"], logs["formation"], false_alarm_rate=0.01, block_s=10.0, out=out
    )
    doc = done.document
    assert done.peaks.shape == (12, 2)  # 3 flights x 4 blocks of 10 s, pairs 2->1 and 3->2
    assert doc["validation"]["fit_blocks"] == 8 and doc["validation"]["blocks"] == 4
    for pair in doc["pairs"]:  # J_th = c x the pair's median block peak, at least every peak
        column = done.peaks[:, done.pairs.index((pair["watcher"], pair["watched"]))]
        assert pair["scale_m"] == pytest.approx(float(np.median(column)))
        assert pair["threshold_m"] == pytest.approx(doc["run_level"]["factor"] * pair["scale_m"])
        assert pair["threshold_m"] >= pair["peak_max_m"] == pytest.approx(column.max())
    # 1e-2 per 40 s flight is 2.5e-3 per 10 s block, 50 times beyond 8 blocks: all said
    assert doc["rate_per_block"] == pytest.approx(1 - 0.99 ** (10 / 40))
    assert any("extrapolation" in w for w in doc["warnings"])
    assert any("cannot confirm" in w for w in doc["warnings"])
    thresholds = out / "thresholds.json"
    quiet = detect_telemetry(logs["held_out"], logs["formation"], thresholds=thresholds)
    assert quiet.alarms == []  # no false alarm on fault-free flights not used to calibrate
    found = detect_telemetry([logs["hardover"]], logs["formation"], thresholds=thresholds)
    first = found.alarms[0]
    assert (first["watcher"], first["watched"]) == (3, 2)
    # the hardover at 20 s: an ALTAV (thrust-to-weight about 2) drifts off its slot for a
    # second before the 1 s rms crosses (the loop's own detectors: 1.4 s on paper, README;
    # 1.05 s here); 1.5 s bounds it
    assert 20.0 < first["time_s"] <= 21.5
    assert (out / "thresholds.png").stat().st_size > 10_000
    assert (out / "peaks.csv").read_text().count("\n") == 1 + 12 * 2


def test_the_plan_channel_is_calibrated_with_the_residue_when_the_formation_has_a_plan(
    logs, tmp_path
):
    # The same flights with the formation's plan (paper's 100 m square at 1 m/s) and the plan
    # channel armed at 5 s (these flights last 40 s): thresholds --telemetry also scales the
    # channel's threshold profile (J_v, J_c) by one factor from the blocks' peak |r|/threshold
    # held over the persistence, never below the largest seen; detect then flies the scaled
    # profile, and the held-out flights raise no alarm on either channel.
    from formation_dfd.telemetry.formation_file import read_formation
    from formation_dfd.workflows.detect import formation_detectors

    formation = tmp_path / "formation.toml"
    formation.write_text(ON_THE_SQUARE)
    out = tmp_path / "thresholds"
    done = calibrate_from_telemetry(
        logs["calibration"], formation, false_alarm_rate=0.01, block_s=10.0, out=out
    )
    plan = done.document["plan"]
    assert plan["blocks"] == 12  # 3 flights x 4 blocks of 10 s (a block half armed counts)
    assert plan["scale"] >= plan["peak_ratio_max"] > 0.0
    tables = formation_detectors(read_formation(formation), thresholds=out / "thresholds.json")
    assert tables.plan.threshold == pytest.approx(0.15 * plan["scale"])  # J_v, m/s
    assert tables.plan.corner_threshold == pytest.approx(0.6 * plan["scale"])
    assert plan["threshold_m_s"] == pytest.approx(tables.plan.threshold)
    quiet = detect_telemetry(logs["held_out"], formation, thresholds=out / "thresholds.json")
    assert quiet.alarms == [] and quiet.plan_traces


def test_a_template_is_learnt_leaving_one_flight_out_and_detect_holds_r_less_it(logs, tmp_path):
    # [detection] plan_template = 5 (m): thresholds --telemetry learns each pair's mean plan
    # residue per 5 m of the watched vehicle's arc, and fits the channel's scale on each
    # flight's |r - mean of the other flights|. Checked against pandas' group means of the
    # flights' own steps (streamed without a template), and the peak ratio recomputed from
    # them; detect then holds r less the saved template, to the bit, and stays quiet.
    import math

    import pandas as pd

    from formation_dfd.telemetry.formation_file import read_formation
    from formation_dfd.telemetry.mapping import read_flights
    from formation_dfd.workflows.detect import formation_detectors, stream_flight

    formation = tmp_path / "formation.toml"
    formation.write_text(ON_THE_SQUARE + "plan_template = 5.0\n")
    out = tmp_path / "thresholds"
    done = calibrate_from_telemetry(
        logs["calibration"], formation, false_alarm_rate=0.01, block_s=10.0, out=out
    )
    plan_doc = done.document["plan"]
    saved = {(q["watcher"], q["watched"]): q for q in plan_doc["template"]["pairs"]}
    assert sorted(saved) == [(2, 1), (3, 2)] and plan_doc["template"]["bin_m"] == 5.0

    form = read_formation(formation)
    tables = formation_detectors(form, thresholds_off=True)
    frames = []
    for k, log in enumerate(read_flights(logs["calibration"], None, form.vehicles)):
        start = float(log.t.min())
        _, by_pair = stream_flight(log, form, tables, 0.01)
        for (w, j), steps in by_pair.items():
            frames.append(
                pd.DataFrame(
                    {
                        "flight": k,
                        "w": w,
                        "j": j,
                        "t": [s.time_s for s in steps],
                        "arc": [s.plan_arc for s in steps],
                        "rx": [s.plan_vector[0] for s in steps],
                        "ry": [s.plan_vector[1] for s in steps],
                        "thr": [s.plan_threshold for s in steps],
                        "holding": [s.holding for s in steps],
                        "ok": [not s.holding and s.time_s >= start + 5.0 - 1e-9 for s in steps],
                    }
                )
            )
    steps = pd.concat(frames)
    steps["bin"] = (steps.arc // 5.0).astype("Int64")
    good = steps[steps.ok & steps.arc.notna()]
    for (w, j), q in saved.items():
        means = good[(good.w == w) & (good.j == j)].groupby("bin")[["rx", "ry"]].mean()
        mean = np.asarray(q["mean_m_s"])
        for b, row in means.iterrows():  # rounded to 1e-6 m/s in the file
            np.testing.assert_allclose(mean[int(b)], row.to_numpy(), atol=1e-6)
        assert sum(q["samples"]) == len(good[(good.w == w) & (good.j == j)])

    # The scale's peak ratio: per flight, |r - the other flights' bin mean| / threshold held
    # over the persistence (0.5 s, the default: |r| counts up before the channel is armed,
    # as in flight), its largest once armed.
    persist = tables.plan.persist_steps
    assert persist == 50
    peak = 0.0
    for (k, w, j), one in steps.groupby(["flight", "w", "j"]):
        others = good[(good.flight != k) & (good.w == w) & (good.j == j)]
        means = others.groupby("bin")[["rx", "ry"]].mean()
        m = means.reindex(one["bin"].fillna(-1).astype(int)).to_numpy()
        assert not np.isnan(m[one.ok.to_numpy()]).any()  # these flights overlap bin for bin
        ratio = np.hypot(one.rx - m[:, 0], one.ry - m[:, 1]) / one.thr
        live = ~one.holding & np.isfinite(ratio)
        held = pd.Series(np.where(live, ratio, 0.0)).rolling(persist).min().to_numpy()
        peak = max(peak, float(np.nanmax(np.where(one.ok, held, np.nan))))
    # The package reads the template from its own bins (not pandas'): equal to rounding.
    assert plan_doc["peak_ratio_max"] == pytest.approx(peak, rel=1e-9)
    assert (
        plan_doc["scale"] >= plan_doc["peak_ratio_max"]
        and plan_doc["template"]["in_sample_scale"] > 0
    )

    thresholds = out / "thresholds.json"
    with_template = detect_telemetry(logs["held_out"], formation, thresholds=thresholds)
    assert with_template.alarms == []
    from formation_dfd.workflows.detect import plan_templates

    templates = plan_templates(thresholds)
    plain_tables = formation_detectors(form, thresholds=thresholds)
    for log in read_flights(logs["held_out"], None, form.vehicles):
        _, raw = stream_flight(log, form, plain_tables, 0.01)
        for (w, j), steps_raw in raw.items():
            _, got, _ = with_template.plan_traces[(str(log.source), w, j)]
            want = [
                math.hypot(s.plan_vector[0] - mx, s.plan_vector[1] - my)
                for s in steps_raw
                for mx, my in [templates[(w, j)].at(s.plan_arc)]
            ]
            held = np.isnan(got)
            assert got[~held].tolist() == np.asarray(want)[~held].tolist()

    # A formation file that names the thresholds file itself runs the same detectors: the
    # plan channel's calibrated profile and the template come with it.
    named = tmp_path / "named.toml"
    named.write_text(formation.read_text() + f"thresholds = '{thresholds.as_posix()}'\n")
    named_tables = formation_detectors(read_formation(named))
    assert named_tables.plan.threshold == pytest.approx(plan_doc["threshold_m_s"], rel=1e-12)
    again = detect_telemetry(logs["held_out"], named)
    for key, (_, got, _) in with_template.plan_traces.items():
        np.testing.assert_array_equal(again.plan_traces[key][1], got)

    # A template learnt on this 400 m square is refused on another plan, in one line.
    from formation_dfd.errors import ScenarioError

    other = tmp_path / "other.toml"
    other.write_text(ON_THE_SQUARE.replace("side = 100.0", "side = 90.0"))
    with pytest.raises(ScenarioError, match=r"2->1 was learnt on a closed plan of 400 m, the "):
        detect_telemetry(logs["held_out"], other, thresholds=thresholds)


def test_a_template_needs_two_flights(logs, tmp_path, capsys):
    formation = tmp_path / "formation.toml"
    formation.write_text(ON_THE_SQUARE + "plan_template = 5.0\n")
    argv = ["thresholds", "--telemetry", str(logs["calibration"][0]), "--formation"]
    argv += [str(formation), "--false-alarm-rate", "0.1", "--block", "5", "--out"]
    assert main([*argv, str(tmp_path / "out")]) == 2
    (line,) = capsys.readouterr().err.splitlines()[-1:]
    assert "plan_template: the template is learnt leaving one flight out; give two" in line
    assert not (tmp_path / "out").exists()


def test_telemetry_thresholds_state_their_evaluation_and_another_one_refuses_them(logs, tmp_path):
    # A J_th is a level of one evaluation (the rms window's rms or the GLR's G, D14): a
    # formation that evaluates by the GLR is calibrated on G and its file says so; detect
    # with the same file on a formation that evaluates by the rms is refused in one line
    # naming the file and the fix, and the GLR formation flies it (no alarm on held-out runs).
    from formation_dfd.errors import ScenarioError
    from formation_dfd.telemetry.formation_file import read_formation
    from formation_dfd.workflows.detect import formation_detectors

    glr = tmp_path / "glr.toml"
    glr.write_text(FORMATION + '[detection]\nevaluation = "glr"\n')
    out = tmp_path / "thresholds"
    done = calibrate_from_telemetry(
        logs["calibration"], glr, false_alarm_rate=0.01, block_s=10.0, out=out
    )
    peak = json.loads((out / "thresholds.json").read_text())["peak"]
    assert peak["evaluation"] == "glr" and peak["glr_horizon_s"] == 1.0
    assert peak["window_s"] == 1.0 and peak["gps_release_s"] == 5.0
    rms_j = calibrate_from_telemetry(
        logs["calibration"], logs["formation"], false_alarm_rate=0.01, block_s=10.0
    )
    assert rms_j.document["peak"]["evaluation"] == "rms"
    # G weighs a second of residue against the step's signature, the cruise bias included
    # (D14): its levels are not the rms's. Measured 8.8 and 8.3 times the rms's J_th on these
    # flights; 6 leaves room for other seeds without letting an rms level pass for G.
    j_glr = [q["threshold_m"] for q in done.document["pairs"]]
    j_rms = [q["threshold_m"] for q in rms_j.document["pairs"]]
    assert all(g > 6.0 * r for g, r in zip(j_glr, j_rms, strict=True)), (j_glr, j_rms)
    with pytest.raises(ScenarioError, match=r"levels of the 'glr' evaluation.*evaluates by 'rms'"):
        formation_detectors(read_formation(logs["formation"]), thresholds=out / "thresholds.json")
    quiet = detect_telemetry(logs["held_out"], glr, thresholds=out / "thresholds.json")
    assert quiet.alarms == []


def test_bad_input_ends_in_one_line_exit_2_and_writes_nothing(logs, tmp_path, capsys):
    f, cal = str(logs["formation"]), [str(p) for p in logs["calibration"]]
    rated = ["thresholds", "--telemetry", *cal, "--formation", f, "--false-alarm-rate", "0.1"]
    short = tmp_path / "short.csv"
    short.write_text("t,vehicle,kind,x,y\n" + "".join(f"{k},1,gps,0,0\n" for k in range(5)))
    empty = tmp_path / "empty_dir"
    empty.mkdir()
    cases = [
        (["identify", "--telemetry", *cal], "give the formation file too, --formation F"),
        (["identify", "--formation", f], "--formation: only with --telemetry"),
        (["identify", "--telemetry", *cal, "--formation", f, "--step", "0"], "--step: 0.0"),
        (["identify", "--telemetry", *cal, "--formation", f, "--seeds", "4"], "do not apply"),
        (["identify", "--telemetry", str(short), "--formation", f], "no row of vehicle 2"),
        (["thresholds", "--telemetry", *cal, "--formation", f], "give --false-alarm-rate P"),
        (
            ["thresholds", "--telemetry", *cal, "--formation", f, "--false-alarm-rate", "2"],
            "--false-alarm-rate: 2.0 must lie strictly between 0 and 1",
        ),
        (
            ["thresholds", "--telemetry", cal[0], "--formation", f, "--false-alarm-rate", "0.1"],
            "blocks of 15 s with a peak",
        ),
        (
            [*rated, "--block", "1"],
            "--block: 1.0; give a block of 2 to 3600 s",
        ),
        (["thresholds", "paper", "--block", "10"], "--block: only with --telemetry"),
        (["design", "--polytope", str(empty)], "holds no polytope.toml"),
    ]
    for argv, message in cases:
        out = tmp_path / "out"
        assert main([*argv, "--out", str(out)]) == 2, argv
        (line,) = capsys.readouterr().err.splitlines()[-1:]
        assert ": error: " in line and message in line, line
        assert not out.exists()


@pytest.mark.slow
def test_the_whole_workflow_on_logs_identify_design_thresholds_detect(tmp_path, capsys):
    # About two minutes, most of it the design's LMIs: printed-law flights with Table 1's noise
    # (the law Eq. (1) with the slot as input describes, docs/telemetry.md), a design of their
    # own, its thresholds, a held-out flight quiet and a hardover found with them.
    formation = tmp_path / "formation.toml"
    formation.write_text(FORMATION)
    f = str(formation)
    printed = {"feedforward": "none", "ideal": False}
    cal = [str(tmp_path / f"cal{k}") for k in range(3)]
    for k, folder in enumerate(cal):
        flight(folder, 60.0, 400 + k, **printed)
    flight(tmp_path / "held", 60.0, 410, **printed)
    hardover = [{"vehicle": 2, "time": 30.0, "kind": "hardover", "motor": 1}]
    flight(tmp_path / "hardover", 40.0, 420, faults=hardover, **printed)
    ident, design, thr = tmp_path / "identify", tmp_path / "design", tmp_path / "thresholds"
    assert main(["identify", "--telemetry", *cal, "--formation", f, "--out", str(ident)]) == 0
    assert not json.loads((ident / "identification.json").read_text())["warnings"]
    assert main(["design", "--polytope", str(ident), "--out", str(design)]) == 0
    argv = ["thresholds", "--telemetry", *cal, "--formation", f, "--design", str(design)]
    assert main([*argv, "--false-alarm-rate", "0.01", "--block", "10", "--out", str(thr)]) == 0
    logs = [str(tmp_path / "held"), str(tmp_path / "hardover")]
    detect = ["detect", *logs, "--formation", f, "--design", str(design)]
    detect += ["--thresholds", str(thr / "thresholds.json")]
    assert main([*detect, "--out", str(tmp_path / "detect")]) == 0
    alarms = json.loads((tmp_path / "detect" / "alarms.json").read_text())["alarms"]
    assert alarms and all(a["log"].startswith(str(tmp_path / "hardover")) for a in alarms)
    assert (alarms[0]["watcher"], alarms[0]["watched"]) == (3, 2)
    assert 30.0 < alarms[0]["time_s"] <= 31.5  # as the fast test's bound, same reason
