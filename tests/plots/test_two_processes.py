"""Figures drawn by two processes: the same files as drawn in turn, whatever the child does."""

from __future__ import annotations

import os
import threading

import pytest

from formation_dfd.plots import two_processes
from formation_dfd.plots.canvas import new_figure
from formation_dfd.plots.two_processes import can_fork, save_figures, shares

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


def test_shares_split_the_work_evenly_and_cover_every_job():
    mine, theirs = shares(JOBS)
    assert sorted(mine + theirs) == list(range(len(JOBS)))
    weight = [sum(JOBS[k][2] for k in side) for side in (mine, theirs)]
    # Heaviest first to the lighter share: the gap is at most the lightest job moved last.
    assert abs(weight[0] - weight[1]) <= 0.1 + 1e-12
    assert shares(JOBS[:1]) == ([0], [])


def test_two_processes_write_the_same_files_as_one(tmp_path):
    (tmp_path / "one").mkdir()
    (tmp_path / "two").mkdir()
    one = save_figures(JOBS, tmp_path / "one", dpi=60, fork=False)
    two = save_figures(JOBS, tmp_path / "two", dpi=60, fork=True)
    assert list(one) == list(two) == [name for name, _, _ in JOBS]
    for name in one:
        assert one[name].read_bytes() == two[name].read_bytes(), name


def test_what_the_child_does_not_save_the_parent_draws(tmp_path):
    # Every figure raises in the child (and a child that dies mid-way is the same to the
    # parent: it reports only what it saved whole): the parent draws all of them.
    parent = os.getpid()
    drawn_here: list[str] = []

    def only_here(name: str, k: int):
        def draw():
            if os.getpid() != parent:
                raise RuntimeError("the child fails")
            drawn_here.append(name)
            return line(k)()

        return draw

    jobs = [(name, only_here(name, k), w) for k, (name, _, w) in enumerate(JOBS)]
    paths = save_figures(jobs, tmp_path, dpi=60, fork=True)
    assert sorted(drawn_here) == sorted(paths)
    assert all(p.stat().st_size > 0 for p in paths.values())


def test_no_fork_beside_another_thread(monkeypatch):
    monkeypatch.setattr(two_processes.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    assert can_fork()
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert not can_fork()  # a lock it holds at the fork would stay held in the child
    finally:
        stop.set()
        other.join()
    monkeypatch.setattr(two_processes.os, "sched_getaffinity", lambda pid: {0})
    assert not can_fork()  # one core: nothing to gain
