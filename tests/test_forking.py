"""A forked child's share: what it reports finished reaches the parent; a failure loses nothing."""

from __future__ import annotations

import os
import time

import pytest

from formation_dfd.forking import Child

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX fork")


def test_the_child_reports_what_it_finished():
    def work(report):
        for k in (3, 1, 4):
            report(k)

    with Child(work) as child:
        pass
    assert child.finished([1, 2, 3, 4]) == [1, 3, 4]


def test_a_failing_child_reports_only_what_it_finished_before():
    def work(report):
        report(0)
        raise RuntimeError("the child fails")

    with Child(work) as child:
        pass
    assert child.finished([0, 1]) == [0]


def test_an_exception_in_the_parent_kills_the_child():
    def work(report):
        time.sleep(60)
        report(0)

    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt), Child(work) as child:
        raise KeyboardInterrupt
    assert time.monotonic() - start < 10  # killed, not waited for
    assert child.finished([0]) == []
    with pytest.raises(ChildProcessError):
        os.waitpid(child.pid, os.WNOHANG)  # reaped: no zombie left
