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


def test_a_child_with_an_inbox_gets_what_is_sent_whole():
    payload = bytes(range(256)) * 12_000  # 3 MB: many times a pipe's buffer

    def work(report, receive):
        data = receive()
        report(len(data))
        report(sum(data) % 1000)

    with Child(work, inbox=True) as child:
        assert child.send(payload)
        with pytest.raises(ValueError, match="inbox"):
            child.send(b"twice")
    assert child.finished([len(payload), sum(payload) % 1000]) == [
        len(payload),
        sum(payload) % 1000,
    ]


def test_a_child_never_sent_to_gets_nothing_and_ends():
    def work(report, receive):
        report(1 if receive() == b"" else 2)

    with Child(work, inbox=True) as child:
        pass
    assert child.finished([1, 2]) == [1]


def test_sending_to_a_child_that_is_gone_says_so():
    def work(report, receive):
        report(0)  # leaves without reading its inbox

    child = Child(work, inbox=True)
    # More than the pipe holds (1 MiB where Linux allows it, forking._widen): the write waits
    # for the child, which exits unread: EPIPE.
    assert not child.send(b"x" * 3_000_000)
    assert child.finished([0]) == [0]


def test_a_child_without_an_inbox_cannot_be_sent_to():
    with Child(lambda report: None) as child:
        with pytest.raises(ValueError, match="inbox"):
            child.send(b"x")
