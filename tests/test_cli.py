"""The console command: a thin layer, exit statuses, whole results folders."""

import json

from formation_dfd.cli import main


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
        "formation-dfd: error: invalid scenario paper (overridden): faults[0].vehicle: "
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
    status = main(["run", "paper", "--vehicles", "3", "--duration", "70", "--fault", "2@65"])
    assert status == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    err = captured.err
    assert "faults: vehicle 2 motor 1 hardover at 65 s" in err
    # One row per follower, with the figures of the JSON on stdout.
    for vehicle, s in summary["formation"]["spacing_error_m"].items():
        assert f"{vehicle:>7}  {s['mean']:6.3f}  {s['max']:6.2f}" in err
    assert "faulty vehicle 2:" in err and "leader:" in err
