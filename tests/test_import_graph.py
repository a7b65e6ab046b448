"""Start-up imports only what the command needs (issue 10, item 1): held as an import graph.

Each case runs ``formation_dfd.cli.main(argv)`` in a fresh interpreter and lists which of the
heavy libraries ended up in ``sys.modules``. A check of what is imported, not of how long it
takes: the wall times are ``benchmarks/startup.py``'s.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import formation_dfd

HEAVY = ("numba", "pydantic", "scipy", "scipy.signal", "control", "matplotlib", "xarray")
HEAVY += ("netCDF4", "cvxpy", "tomlkit")

RUN_MAIN = """
import contextlib, io, sys
from formation_dfd.cli import main
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    status = main(sys.argv[1:])
assert status == 0, status
"""


def loaded_after(code: str, argv: list[str], cwd: Path) -> set[str]:
    """The heavy modules a fresh interpreter has imported after running ``code``."""
    report = f"import json, sys\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    env = {**os.environ, "PYTHONPATH": str(Path(formation_dfd.__file__).parents[1])}
    out = subprocess.run(
        [sys.executable, "-c", f"{code}\n{report}", *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def imported_by(argv: list[str], cwd: Path) -> set[str]:
    """The heavy modules imported by ``formation-dfd ARGV`` (which must succeed)."""
    return loaded_after(RUN_MAIN, argv, cwd)


@pytest.fixture(scope="module")
def warm_loop() -> None:
    """The simulation loop in the on-disk cache, so that the probes load it, not compile it."""
    from formation_dfd.scenarios import load_scenario
    from formation_dfd.simulation.engine import simulate

    simulate(load_scenario("paper").override(n_vehicles=2, duration=1.0, faults=[]))


def test_import_of_the_package_is_light(tmp_path):
    assert loaded_after("import formation_dfd", [], tmp_path) == set()


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["identify", "--help"]])
def test_help_imports_no_heavy_library(tmp_path, argv):
    assert imported_by(argv, tmp_path) == set()


SMALL_RUN = ["run", "paper", "--vehicles", "2", "--duration", "2", "--no-fault"]


def test_run_without_out_imports_no_writer_nor_plotter(tmp_path, warm_loop):
    assert imported_by(SMALL_RUN, tmp_path) == {"numba", "pydantic", "scipy"}


def test_run_with_out_imports_what_writing_needs(tmp_path, warm_loop):
    bare = imported_by([*SMALL_RUN, "--out", "bare", "--no-figures"], tmp_path)
    # traces.nc is written with netCDF4 alone (results/traces_file.py): no xarray, no pandas
    assert bare == {"numba", "pydantic", "scipy", "netCDF4"}
    assert (tmp_path / "bare" / "traces.nc").is_file()
    figures = imported_by([*SMALL_RUN, "--out", "figures"], tmp_path)
    # The figures are drawn by the process forked for them (plots/figure_worker.py): the
    # command's own process imports no Matplotlib when that process does its work.
    assert figures == bare
    assert sorted(p.name for p in (tmp_path / "figures").glob("*.png"))


def test_show_needs_the_schema_and_the_toml_writer_only(tmp_path):
    assert imported_by(["show", "paper"], tmp_path) == {"numba", "pydantic", "scipy", "tomlkit"}
