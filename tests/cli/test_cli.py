"""The console command: a thin layer, exit statuses, whole results folders, one voice."""

import json
import os
import pty
import re
import select
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import formation_dfd
from formation_dfd.cli import COMMANDS, build_parser, main


def test_run_writes_results(tmp_path, capsys):
    out = tmp_path / "run"
    status = main(
        ["run", "paper", "--duration", "70", "--no-fault", "--seed", "4", "--out", str(out)]
    )
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 4 and summary["faults"] == [] and summary["duration_s"] == 70.0
    assert set(summary["formation"]["spacing_error_m"]) == {str(i) for i in range(2, 10)}
    assert json.loads(capsys.readouterr().out)["status"] == "complete"


def test_faults_from_the_command_line(tmp_path):
    out = tmp_path / "f"
    status = main(
        [
            "run",
            "paper",
            "--vehicles",
            "3",
            "--duration",
            "20",
            "--fault",
            "2@5:motor_off:3",
            "--trajectory",
            "circle",
            "--out",
            str(out),
            "--no-figures",
        ]
    )
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["faults"] == [{"vehicle": 2, "motor": 3, "kind": "motor_off", "time_s": 5.0}]
    assert not (out / "paths.png").exists()


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    assert main(["run", "paper", "--fault", "12@10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "formation-dfd run: error: invalid scenario paper (overridden): faults[0].vehicle: "
        "vehicle 12 is unknown; vehicles are numbered 1..9"
    ]
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nmass = 'heavy'\n")
    assert main(["run", str(bad)]) == 2
    assert "vehicle.mass" in capsys.readouterr().err
    assert not list(tmp_path.glob(".*"))


def test_nan_run_exits_3(tmp_path, capsys):
    bad = tmp_path / "stiff.toml"
    bad.write_text("duration = 10.0\n[vehicle]\ninertia_pitch = 1e-6\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o"), "--no-figures"]) == 3
    assert "stopped being finite" in capsys.readouterr().err
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["status"] == "nan_value"


def test_run_prints_a_readable_headline(capsys):
    argv = ["run", "paper", "--vehicles", "3", "--duration", "70", "--fault", "2@65"]
    status = main([*argv, "--no-detection"])
    assert status == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    err = captured.err
    assert "faults: vehicle 2 motor 1 hardover at 65 s" in err
    # One row per follower, with the figures of the JSON on stdout.
    for vehicle, s in summary["formation"]["spacing_error_m"].items():
        assert f"{vehicle:>7}  {s['mean']:6.3f}  {s['max']:6.2f}" in err
    assert "faulty vehicle 2:" in err and "leader:" in err
    # Without detectors the closest approach and the flipped vehicles close the headline.
    close = summary["closest_approach"]
    a, b = close["vehicles"]
    assert f"closest approach: {close['min_m']:.2f} m, vehicles {a} and {b}" in err
    assert err.index("faulty vehicle 2:") < err.index("closest approach:")
    assert "pitch or roll beyond 90 deg (Eq. (A1) no longer valid): " in err
    assert "detection (" not in err and summary["detection"]["enabled"] is False


def test_run_headline_shows_the_detectors_first(tmp_path, capsys):
    # Every key defaults to the paper's value; the faults are the paper's, from the options.
    scenario = tmp_path / "detect.toml"
    scenario.write_text('duration = 170.0\n[detection]\nenabled = true\nthresholds = "analytic"\n')
    assert main(["run", str(scenario), "--fault", "2@150", "--fault", "6@150"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    # stdout: the JSON of before, plus the summary's new keys.
    assert set(out) == {
        "status",
        "formation",
        "detection",
        "closest_approach",
        "attitude_beyond_90deg",
    }
    det = out["detection"]
    lines = captured.err.splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("detection ("))
    assert first < next(i for i, line in enumerate(lines) if line.startswith("faults: "))
    headline = "\n".join(lines[first:])
    assert lines[first].startswith("detection (thresholds: analytic): 2 of 2 faulty vehicles")
    # Measured: 3 detects 2 and 7 detects 6 about 1.4 s after t_f (the paper: 4 s and 9 s).
    assert set(det["detections"]) == {"2", "6"}
    for vehicle, d in det["detections"].items():
        assert f"vehicle {vehicle} by {d['detected_by']} after {d['delay_s']:.2f} s" in headline
    assert "  missed: none" in headline
    false = det["false_alarms"]
    causes = {c: sum(a["cause"] == c for a in false) for c in ("faulty_watcher", "secondary")}
    assert (
        f"false alarms: {len(false)} ({causes['faulty_watcher']} by a faulty watcher, "
        f"{causes['secondary']} secondary" in headline
    )
    for a in false:
        assert f"{a['watcher']} about {a['watched']} at {a['time_s']:.2f} s" in headline
    assert f"  recoveries: {len(det['recoveries'])}" in headline
    for r in det["recoveries"]:
        assert f"{r['vehicle']} at {r['time_s']:.2f} s drops {r['dropped']}, " in headline
    links = det["links_at_end"]
    assert f"3 <- {'+'.join(map(str, links['3']))}" in headline
    # The orphans (2 and 6, faulty, with nobody left to follow) fly their slots of the plan.
    orphans = [r["vehicle"] for r in det["recoveries"] if r["outcome"] != "recovered"]
    assert orphans and all(det["roles_at_end"][str(v)] == "leader" for v in orphans)
    flat = " ".join(headline.split())  # the headline wraps its long lines
    assert all(f" {v} flies its slot of the plan from " in flat for v in orphans)
    close = out["closest_approach"]
    assert f"closest approach: {close['min_m']:.2f} m" in headline
    for v, f in out["attitude_beyond_90deg"].items():
        assert f"{v} from {f['first_s']:g} s" in headline


def test_headline_flags_an_unsafe_approach_and_counts_long_lists():
    from formation_dfd.cli.run import HEADLINE_LISTED, format_headline

    n_false = HEADLINE_LISTED + 3
    summary = {
        "faults": [{"vehicle": 9, "motor": 2, "kind": "motor_off", "time_s": 40.0}],
        "formation": {"spacing_error_m": {}, "settle_time_s": 60.0},
        "detection": {
            "enabled": True,
            "thresholds": {"source": {"rule": "paper", "scale": "1.2"}},
            "detections": {},
            "missed": [{"vehicle": 9, "fault_time_s": 40.0, "watched": False}],
            "false_alarms": [
                {
                    "watcher": 3,
                    "watched": 2,
                    "time_s": 10.0 + k,
                    "axis": "x",
                    "rms": 0.2,
                    "threshold": 0.12,
                    "cause": "fault_free",
                }
                for k in range(n_false)
            ],
            "recoveries": [
                {
                    "vehicle": 3,
                    "time_s": 10.0,
                    "dropped": 2,
                    "outcome": "orphan_out_of_range",
                    "follows": [],
                }
            ],
            "links_at_end": {str(v): [v - 1] if v > 1 else [] for v in range(1, 21)},
            "roles_at_end": {"3": "hovering"},
        },
        "closest_approach": {
            "min_m": 0.12,
            "time_s": 55.0,
            "vehicles": [4, 5],
            "safety_distance_m": 0.3,
            "below_safety": True,
        },
        "attitude_beyond_90deg": {},
    }
    text = format_headline(summary)
    assert text.startswith("detection (thresholds: paper x 1.2): 0 of 1 faulty vehicles")
    assert "missed: 9 (fault at 40 s, watched by nobody)" in text
    assert f"false alarms: {n_false} (0 by a faulty watcher, 0 secondary, {n_false} in" in text
    assert "... and 3 more (summary.json)" in text
    assert "3 at 10.00 s drops 2, every candidate out of sensing range" in text
    # Twenty vehicles: only those re-linked are listed.
    assert "links at the end (vehicle <- what it follows): 3 <- 2 (those re-linked" in text
    assert "safe mode: 3 hovering from 10.00 s (every candidate out of sensing range)" in text
    assert "closest approach: 0.12 m, vehicles 4 and 5 at 55 s (BELOW the safety distance" in text
    assert "pitch or roll beyond 90 deg (Eq. (A1) no longer valid): none" in text
    # The detectors' part wraps at HEADLINE_WIDTH (96) characters.
    assert all(len(line) <= 96 for line in text.split("\nfaults: ")[0].splitlines())


def test_an_error_in_an_overridden_file_names_the_file(tmp_path, capsys):
    scenario = tmp_path / "mine.toml"
    assert main(["show", "paper", "--write", str(scenario)]) == 0
    capsys.readouterr()
    # The file keeps the paper's name and its fault at 150 s, after the end of a 120 s run.
    assert main(["run", str(scenario), "--duration", "120"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"formation-dfd run: error: invalid scenario {scenario} (overridden): ")
    assert "faults[0].time" in line


@pytest.mark.parametrize(
    ("argv", "prefix"),
    [
        (["run", "paper", "--vehicles", "many"], "formation-dfd run: error: argument --vehicles"),
        (["run", "no-such-scenario"], "formation-dfd run: error: no scenario 'no-such-scenario'"),
        (["run"], "formation-dfd run: error: the following arguments are required: scenario"),
        (["show", "paper", "--fault", "2@x"], "formation-dfd show: error: --fault '2@x'"),
        (["first-order", "--tau", "0"], "formation-dfd first-order: error: --tau: "),
        (["first-order", "--Lo"], "formation-dfd first-order: error: argument --Lo"),
        (["identify", "--seeds", "-1"], "formation-dfd identify: error: --seeds: "),
        (["identify", "--dration", "5"], "formation-dfd identify: error: unrecognized arguments"),
        (["fly"], "formation-dfd: error: argument COMMAND: invalid choice: 'fly'"),
        ([], "formation-dfd: error: the following arguments are required: COMMAND"),
    ],
)
def test_every_command_errs_in_one_voice(tmp_path, monkeypatch, capsys, argv, prefix):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    (line,) = captured.err.splitlines()
    assert line.startswith(prefix), line
    assert captured.out == "" and list(tmp_path.iterdir()) == []


def test_version_is_the_installed_distribution(capsys):
    assert main(["--version"]) == 0
    try:
        expected = metadata.version("formation-dfd")
    except metadata.PackageNotFoundError:  # running from a source tree
        expected = formation_dfd.__version__
    assert capsys.readouterr().out == f"formation-dfd {expected}\n"


@pytest.mark.parametrize("command", [c.name for c in COMMANDS])
def test_help_gives_an_example_and_the_exit_statuses(capsys, command):
    assert main([command, "--help"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: formation-dfd {command} ")
    examples = text.split("example", 1)[1].split("exit status", 1)[0]
    assert f"  formation-dfd {command} " in examples
    assert "exit status: 0 " in text and "; 2 bad" in text


def test_out_is_the_same_option_in_every_command():
    outs = {}
    for action in build_parser()._subparsers._group_actions[0].choices.items():
        name, parser = action
        for option in parser._actions:
            if "--out" in option.option_strings:
                outs[name] = (option.metavar, option.default)
    # show prints its TOML (or --write FILE): the others write a folder.
    assert outs == {
        name: ("DIR", None)
        for name in (
            "run",
            "first-order",
            "identify",
            "design",
            "thresholds",
            "campaign",
            "detect",
            "rules",
            "paper",
        )
    }


def _run_on_a_terminal(argv: list[str]) -> tuple[str, str, int]:
    """Run the console command with stdout on a pseudo-terminal; its stdout, stderr, status."""
    leader, follower = pty.openpty()
    env = {**os.environ, "PYTHONPATH": str(Path(formation_dfd.__file__).parents[1])}
    with subprocess.Popen(
        [sys.executable, "-m", "formation_dfd.cli", *argv],
        stdout=follower,
        stderr=subprocess.PIPE,
        env=env,
    ) as process:
        os.close(follower)
        out = b""
        while select.select([leader], [], [], 120)[0]:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # EIO: the command has closed the terminal
                break
            if not chunk:
                break
            out += chunk
        err = process.stderr.read().decode()
        status = process.wait(timeout=120)
    os.close(leader)
    # Numba's colorama resets the terminal's colours at exit: an escape sequence, no text.
    return re.sub(r"\x1b\[[0-9;]*m", "", out.decode()), err, status


def test_a_person_at_a_terminal_sees_the_table_alone():
    from formation_dfd import simulate
    from formation_dfd.scenarios import load_scenario

    small = ["run", "paper", "--vehicles", "2", "--duration", "2", "--no-fault"]
    simulate(load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[]))  # warm cache
    out, err, status = _run_on_a_terminal(small)
    assert status == 0 and out == "" and "  vehicle    mean     max  samples" in err
    out, err, status = _run_on_a_terminal([*small, "--json"])
    assert status == 0 and json.loads(out)["status"] == "complete"
    assert "compiling" not in err  # the cache is warm


def test_no_compile_notice_once_the_loop_is_compiled(capsys):
    argv = ["run", "paper", "--vehicles", "2", "--duration", "5", "--no-fault"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(argv) == 0
    assert "compiling" not in capsys.readouterr().err
