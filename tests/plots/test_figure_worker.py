"""The figures' process made ready before the flight: the same files as drawn by the command
itself, whether the worker draws them all or dies before it is handed the run."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX fork")

# In a fresh interpreter: in the test process, threads left by other tests keep save_figures
# from forking (plots.two_processes), and the worker must be forked before the flight.
IN_FRESH_PROCESS = r"""
import os, signal, sys, threading
from pathlib import Path

import formation_dfd as fd
from formation_dfd.plots.figure_worker import FigureWorker
from formation_dfd.plots.run import figure_jobs, plot_run

assert threading.active_count() == 1
root = Path(sys.argv[1])
(root / "killed").mkdir()
fault = fd.Fault(vehicle=2, time=2.0, kind="motor_off")
scenario = fd.load_scenario("paper").override(n_vehicles=3, duration=6.0, faults=[fault])

worker = FigureWorker(fork=True)
assert worker.forked
handed = FigureWorker(fork=True)  # handed the run, waited for later (result.save's order)
abandoned = FigureWorker(fork=True)  # handed the run, never waited for
killed = FigureWorker(fork=True)
os.kill(killed._child.pid, signal.SIGKILL)  # dies before it is handed the run
result = fd.simulate(scenario, seed=1)
jobs = figure_jobs(result)
names = [name for name, _, _ in jobs]
assert "residue_rms" in names and "recovery_paths" in names, names

reference = plot_run(result, root / "reference")  # drawn by this process (and its fork)
with worker:
    drawn = plot_run(result, root / "worker", worker=worker)
assert not worker.forked  # used once, then gone
with killed:
    redrawn = killed.save_figures(result, jobs, root / "killed", dpi=110)
(root / "handed").mkdir()
with handed:
    finish = handed.hand(result, jobs, root / "handed", dpi=110)
    assert not handed.forked
    (root / "handed" / "meanwhile.txt").write_text("written while the worker draws")
    waited = finish()
pid = abandoned._child.pid
(root / "abandoned").mkdir()
with abandoned:
    abandoned.hand(result, jobs, root / "abandoned", dpi=110)
try:
    os.kill(pid, 0)
    raise AssertionError("the worker handed a run and never waited for lives on")
except ProcessLookupError:
    pass
assert not FigureWorker(fork=False).forked  # one core: its save_figures is the killed one's
for paths in (drawn, redrawn, waited):
    assert list(paths) == names
    for name in names:
        assert paths[name].read_bytes() == reference[name].read_bytes(), name

# A worker that is never used is killed on leaving, with nothing left behind.
with FigureWorker(fork=True) as idle:
    pid = idle._child.pid
try:
    os.kill(pid, 0)
except ProcessLookupError:
    print("ok")
"""


@pytest.mark.slow
def test_the_worker_writes_the_files_the_command_would_and_covers_its_failure(tmp_path):
    out = subprocess.run(
        [sys.executable, "-c", IN_FRESH_PROCESS, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]


# What the figures' process imports to unpickle a run and draw it (figure_worker._warm_up), and
# the marks of what it must not need: SciPy's linear algebra and Numba's compiler, which a cfunc
# built at import pulled in (0.4 s and 0.14 s: they delayed the worker past the flight's end).
WORKER_IMPORTS = r"""
import sys
import formation_dfd.simulation.engine, formation_dfd.plots.run, formation_dfd.plots.detection
import formation_dfd.plots.formation, formation_dfd.faults
heavy = [m for m in ("scipy.linalg", "numba.np.arraymath", "cffi") if m in sys.modules]
print(" ".join(heavy))
"""


def test_the_worker_needs_neither_scipy_linalg_nor_numbas_compiler():
    # A fresh interpreter: the test process has imported everything already.
    out = subprocess.run(
        [sys.executable, "-c", WORKER_IMPORTS], capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == []
