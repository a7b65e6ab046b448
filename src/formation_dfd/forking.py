"""A share of the work done by a forked child, where the machine has a second core for it.

Two jobs of a command are long, single-core and split in two well: the first compilation of
the fleet loop (``simulation.compile_loop``) and the figures of a results folder
(``plots.two_processes``). Each forks once: the child does its share and exits, this process
does the rest, then waits for it. What the child produced reaches this process through a file
(Numba's disk cache, a PNG) and a pipe saying what was finished, so a child that fails, or is
killed, costs time, never a result: this process does what the child did not report done.

A fork is made only where it is safe and pays: a POSIX ``fork``, two or more cores this process
may run on, and no other thread, except those that promise to touch nothing but stderr (the
compile notice's spinner, :data:`STDERR_ONLY_THREADS`): a lock that another thread held at the
fork would stay held forever in the child. The child writes to no inherited stream either
(its ``sys.stdout`` and ``sys.stderr`` are ``os.devnull``), and leaves with ``os._exit`` (no
atexit handler, no flushing of what this process had buffered).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable

__all__ = ["FORK_VARIABLE", "STDERR_ONLY_THREADS", "Child", "can_fork"]

# Threads (by name) that only ever write to stderr and wait on their own event.
STDERR_ONLY_THREADS = frozenset({"compile-notice"})


# Set to "0" to keep every job in one process (a host where forking is unwelcome: MPI, a
# debugger, a process that holds locks of its own).
FORK_VARIABLE = "FORMATION_DFD_FORK"


def can_fork() -> bool:
    """Whether a share of the work may go to a forked child: POSIX fork, two or more usable
    cores, no thread other than the main one and :data:`STDERR_ONLY_THREADS`, and not
    ``FORMATION_DFD_FORK=0`` in the environment."""
    if not hasattr(os, "fork") or os.environ.get(FORK_VARIABLE, "1").strip() == "0":
        return False
    main = threading.main_thread()
    if threading.current_thread() is not main:
        return False
    if threading.active_count() > 1:
        others = [t for t in threading.enumerate() if t is not main]
        if any(t.name not in STDERR_ONLY_THREADS for t in others):
            return False
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) >= 2
    return (os.cpu_count() or 1) >= 2


class Child:
    """A forked child that runs ``work(report)`` and exits; ``report(key)`` tells this process
    that the item ``key`` (an int) is finished, whole.

    With ``inbox=True`` the child runs ``work(report, receive)``: ``receive()`` waits for what
    this process hands it with :meth:`send` (b"" if this process closed the way unsent, or
    died), so a child can be forked early, prepare, and wait there for its input.

    Use it as a context manager: on leaving, the child is waited for (after the block ended
    normally) or killed (after an exception, a signal's included). :meth:`finished` gives the
    keys it reported, once it has exited.
    """

    def __init__(self, work: Callable[..., object], *, inbox: bool = False) -> None:
        self._read, write = os.pipe()
        if inbox:
            receive_end, self._send = os.pipe()
            _widen(self._send)
        parent = os.getpid()
        self.pid = os.fork()
        if self.pid == 0:  # the child
            os.close(self._read)
            status = 1
            try:
                sys.stdout = sys.stderr = open(os.devnull, "w")
                report = lambda key: os.write(write, f"{int(key)}\n".encode())  # noqa: E731
                if inbox:
                    os.close(self._send)
                    work(report, lambda: _receive(receive_end, parent))
                else:
                    work(report)
                status = 0
            except BaseException:
                pass
            finally:
                os._exit(status)
        os.close(write)
        if inbox:
            os.close(receive_end)
        else:
            self._send = -1
        self._done: set[int] | None = None

    def send(self, data: bytes) -> bool:
        """Hand ``data`` to the child (``inbox=True``), whole: its ``receive()`` returns it.
        Once only; False if the child is gone (it cannot take it)."""
        if self._send < 0:
            raise ValueError("this child has no inbox (Child(..., inbox=True)) or was sent to")
        try:
            for view in (memoryview(len(data).to_bytes(8, "little")), memoryview(data)):
                while view:
                    view = view[os.write(self._send, view) :]
            return True
        except OSError:  # EPIPE: the child has exited
            return False
        finally:
            os.close(self._send)
            self._send = -1

    def wait(self) -> set[int]:
        """Wait for the child to exit; the keys it reported finished."""
        if self._done is None:
            if self._send >= 0:  # nothing was sent: the child's receive() gives b""
                os.close(self._send)
                self._send = -1
            with os.fdopen(self._read, "rb") as reports:
                keys = reports.read().split()
            os.waitpid(self.pid, 0)
            self._done = {int(k) for k in keys}
        return self._done

    def kill(self) -> None:
        """Stop the child (if it still runs) and reap it."""
        if self._done is not None:
            return
        try:
            os.kill(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self.pid, 0)
        os.close(self._read)
        if self._send >= 0:
            os.close(self._send)
            self._send = -1
        self._done = set()

    def finished(self, keys: Iterable[int]) -> list[int]:
        """Those of ``keys`` the child reported (waits for it)."""
        done = self.wait()
        return [k for k in keys if k in done]

    def __enter__(self) -> Child:
        return self

    def __exit__(self, kind: object, value: object, traceback: object) -> None:
        if kind is None:
            self.wait()
        else:
            self.kill()


def _widen(fd: int) -> None:
    """Make the pipe ``fd`` hold 1 MiB (Linux; 64 KiB by default), where the system allows it:
    the 12 MB run that ``run --out`` hands over crosses it in about 12 writes rather than 200."""
    try:
        import fcntl

        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, 1 << 20)
    except (ImportError, AttributeError, OSError):  # not Linux, or above pipe-max-size
        pass


def _receive(fd: int, parent: int) -> bytes | bytearray:
    """What the parent process ``parent`` sends on the pipe ``fd`` (:meth:`Child.send`): its
    length (8 bytes), then its bytes; b"" if the parent closes the pipe first or dies.

    The bytes are read straight into one buffer of their size: the run that ``run --out``
    hands its figures' process (12 MB) arrives in 0.02 s, where reading it in chunks and
    joining them took 0.05 s. The parent's death is checked every second too: a process it
    forked later may hold a copy of the pipe's writing end, which would keep the pipe from
    ever closing.
    """
    import select

    def fill(view: memoryview) -> bool:
        got = 0
        while got < len(view):
            ready, _, _ = select.select([fd], [], [], 1.0)
            if not ready:
                if os.getppid() != parent:
                    return False
                continue
            n = os.readv(fd, [view[got:]])
            if n == 0:
                return False
            got += n
        return True

    try:
        header = bytearray(8)
        if not fill(memoryview(header)):
            return b""
        data = bytearray(int.from_bytes(header, "little"))
        return data if fill(memoryview(data)) else b""
    finally:
        os.close(fd)
