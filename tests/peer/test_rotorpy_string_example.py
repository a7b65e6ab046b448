"""examples/rotorpy_string.py: a short flight written as a folder that ``detect`` can read, and
bad options ending in one line with status 2. Skipped without RotorPy (the ``peer`` extra)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip(
    "rotorpy", reason="RotorPy is the optional peer extra: pip install -e '.[peer]'"
)

from formation_dfd.telemetry.formation_file import read_formation
from formation_dfd.telemetry.table import read_telemetry

SCRIPT = Path(__file__).resolve().parents[2] / "examples" / "rotorpy_string.py"


@pytest.fixture(scope="module")
def example(load_script):
    return load_script(SCRIPT)


def test_a_short_flight_is_written_whole(example, tmp_path, capsys):
    out = tmp_path / "flight"
    args = ["--vehicles", "2", "--duration", "0.6", "--fault", "2@0.3:motor_off:2"]
    assert example.main([*args, "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert names == {"telemetry.csv", "formation.toml", "truth.csv", "truth.json", "paths.png"}
    formation = read_formation(out / "formation.toml")
    read_telemetry(out / "telemetry.csv", vehicles=formation.vehicles)
    truth = json.loads((out / "truth.json").read_text())
    (fault,) = truth["flight"]["faults"]
    assert (fault["vehicle"], fault["kind"], fault["rotor"]) == (2, "motor_off", 2)
    assert "fault motor_off on vehicle 2" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("option", "named"),
    [
        (["--fault", "2@1:lock_in_place"], "rotor fault"),
        (["--wind", "1,2"], "wind"),
        (["--relative-period", "0.013"], "relative_period"),
    ],
)
def test_bad_options_end_in_one_line(example, option, named, tmp_path, capsys):
    assert example.main([*option, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0]
    assert not (tmp_path / "x").exists()
