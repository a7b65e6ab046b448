"""Figures drawn by two processes: the same files as drawn in turn, whatever the child does."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from formation_dfd import forking
from formation_dfd.plots.canvas import new_figure
from formation_dfd.plots.two_processes import can_fork, heaviest_first

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX fork")


def line(k: int):
    def draw():
        fig = new_figure(3, 2)
        ax = fig.add_subplot()
        ax.plot([0, 1, 2], [0, k, k * k], label=f"figure {k}")
        ax.set_title(f"figure {k}")
        ax.legend()
        return fig

    return draw


JOBS = [(f"f{k}", line(k), w) for k, w in enumerate([0.9, 0.4, 0.35, 0.3, 0.25, 0.15, 0.1])]


def test_the_queue_hands_out_the_heaviest_first_and_every_job_once():
    order = heaviest_first(JOBS)
    assert sorted(order) == list(range(len(JOBS)))
    assert [JOBS[k][2] for k in order] == sorted((w for _, _, w in JOBS), reverse=True)
    assert heaviest_first([("a", None, 1.0), ("b", None, 1.0)]) == [0, 1]  # ties: list order


# The forks run in a fresh interpreter: in the test process, threads left by other tests (a
# lock one holds at the fork stays held in the child) are why save_figures would not fork.
IN_FRESH_PROCESS = r"""
import os, sys, threading
from pathlib import Path
sys.path.insert(0, sys.argv[2])
from test_two_processes import JOBS, line
from formation_dfd.plots.two_processes import save_figures

assert threading.active_count() == 1
root = Path(sys.argv[1])
(root / "one").mkdir()
(root / "two").mkdir()
(root / "fails").mkdir()
one = save_figures(JOBS, root / "one", dpi=60, fork=False)
two = save_figures(JOBS, root / "two", dpi=60, fork=True)
assert list(one) == list(two) == [name for name, _, _ in JOBS]
for name in one:
    assert one[name].read_bytes() == two[name].read_bytes(), name

# The queue hands each job to exactly one process: every figure drawn once, by either.
(root / "once").mkdir()
log = root / "drawn.log"

def logged(name, k):
    def draw():
        with open(log, "a") as f:  # O_APPEND: lines of both processes kept whole
            f.write(f"{name} {os.getpid()}\n")
        return line(k)()
    return draw

save_figures([(n, logged(n, k), w) for k, (n, _, w) in enumerate(JOBS)], root / "once", 60, True)
drawn = [entry.split()[0] for entry in log.read_text().splitlines()]
assert sorted(drawn) == sorted(name for name, _, _ in JOBS), drawn

# Every figure raises in the child (a child that dies mid-way is the same to the parent: it
# reports only what it saved whole): the parent draws all of them.
parent, drawn_here = os.getpid(), []

def only_here(name, k):
    def draw():
        if os.getpid() != parent:
            raise RuntimeError("the child fails")
        drawn_here.append(name)
        return line(k)()
    return draw

jobs = [(name, only_here(name, k), w) for k, (name, _, w) in enumerate(JOBS)]
paths = save_figures(jobs, root / "fails", dpi=60, fork=True)
assert sorted(drawn_here) == sorted(paths), drawn_here
assert all(p.stat().st_size > 0 for p in paths.values())
print("ok")
"""


def test_two_processes_write_the_same_files_as_one_and_cover_a_failing_child(tmp_path):
    out = subprocess.run(
        [sys.executable, "-c", IN_FRESH_PROCESS, str(tmp_path), str(Path(__file__).parent)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr


def test_no_fork_beside_another_thread_or_on_one_core(monkeypatch):
    import threading

    class Other:
        name = "a-worker"

    main = threading.main_thread()
    monkeypatch.setattr(forking.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.setattr(forking.threading, "active_count", lambda: 1)
    monkeypatch.setattr(forking.threading, "enumerate", lambda: [main])
    assert can_fork()
    monkeypatch.setattr(forking.threading, "active_count", lambda: 2)
    monkeypatch.setattr(forking.threading, "enumerate", lambda: [main, Other()])
    assert not can_fork()  # a lock another thread holds at the fork stays held in the child
    Other.name = "compile-notice"  # the spinner: writes to stderr only, the child to none
    assert can_fork()
    monkeypatch.setenv("FORMATION_DFD_FORK", "0")
    assert not can_fork()  # the user said no
    monkeypatch.delenv("FORMATION_DFD_FORK")
    monkeypatch.setattr(forking.os, "sched_getaffinity", lambda pid: {0})
    assert not can_fork()  # one core: nothing to gain
