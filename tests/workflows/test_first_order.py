"""``formation-dfd first-order``: the job's function and the command through cli.main."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from formation_dfd.cli import main
from formation_dfd.detection.first_order import FirstOrderParams, figures
from formation_dfd.results.folder import MARKER_NAME
from formation_dfd.workflows import first_order as job


def _run(argv: list[str]) -> int:
    return main(["first-order", *argv])


def test_run_writes_the_whole_folder(tmp_path: Path) -> None:
    out = tmp_path / "fo"
    report = job.run_first_order(FirstOrderParams(), out)
    names = {p.name for p in out.iterdir()}
    assert names == {job.JSON_NAME, job.FIG3_NAME, job.TRADEOFF_NAME, job.TEAM_NAME, MARKER_NAME}
    assert all(p.stat().st_size > 0 for p in report.files)
    data = json.loads((out / job.JSON_NAME).read_text())
    f = figures(FirstOrderParams())
    for key in ("hinf_norm", "threshold", "lambda_h", "min_detectable_fault"):
        assert data[key] == pytest.approx(getattr(f, key), rel=1e-12)
    assert data["parameters"] == {
        "a": 1.0,
        "a_tilde": 0.0,
        "Lo": 2.0,
        "tau_f": 5.0,
        "tau": 1.0,
        "e_bar": 0.1,
    }
    designs = [t["design"] for t in data["team"]]
    assert designs[0] == "paper printed" and designs[1].startswith("Luenberger")
    assert data["team"][0]["cruise_bias"] == "inf"  # JSON has no infinity
    # Nothing left beside it.
    assert [p.name for p in tmp_path.iterdir()] == ["fo"]


def test_cli_options_reach_the_figures(tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    argv = [
        "--a",
        "0.5",
        "--a-tilde",
        "0.1",
        "--Lo",
        "3",
        "--tau-f",
        "2",
        "--tau",
        "0.5",
        "--e-bar",
        "0.2",
        "--out",
        str(out),
        "--no-team",
    ]
    assert _run(argv) == 0
    data = json.loads((out / job.JSON_NAME).read_text())
    expected = figures(FirstOrderParams(a=0.5, a_tilde=0.1, lo=3.0, tau_f=2.0, tau=0.5, e_bar=0.2))
    assert data["min_detectable_fault"] == pytest.approx(expected.min_detectable_fault, rel=1e-12)
    assert data["parameters"]["Lo"] == 3.0 and data["team"] == []
    assert "D_min" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--a", "-1"], "--a"),
        (["--tau", "0"], "--tau"),
        (["--tau-f", "-2"], "--tau-f"),
        (["--Lo", "-0.5"], "--Lo"),
        (["--e-bar", "-1"], "--e-bar"),
        (["--a-tilde", "-1"], "--a-tilde"),
        (["--a", "nan"], "--a"),
    ],
)
def test_bad_parameters_exit_2_with_one_line(tmp_path: Path, capsys, argv, option) -> None:
    out = tmp_path / "never"
    assert _run([*argv, "--out", str(out), "--no-team"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option + ":" in err and "Traceback" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_rerun_replaces_an_earlier_output_but_not_a_foreign_folder(tmp_path: Path, capsys) -> None:
    out = tmp_path / "fo"
    assert _run(["--out", str(out), "--no-team"]) == 0
    assert _run(["--out", str(out), "--no-team", "--Lo", "5"]) == 0
    assert json.loads((out / job.JSON_NAME).read_text())["parameters"]["Lo"] == 5.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fo"]
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    capsys.readouterr()
    assert _run(["--out", str(foreign), "--no-team"]) == 2
    assert "--out" in capsys.readouterr().err
    assert [p.name for p in foreign.iterdir()] == ["notes.txt"]


def test_failure_while_writing_leaves_nothing(tmp_path: Path, monkeypatch) -> None:
    from formation_dfd.plots import first_order as plots

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(plots, "plot_tradeoff", boom)
    with pytest.raises(RuntimeError):
        job.run_first_order(FirstOrderParams(), tmp_path / "fo", with_team=False)
    assert list(tmp_path.iterdir()) == []
