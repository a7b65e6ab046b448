"""SIGINT and SIGTERM, handled the same way in every command.

A command runs inside :func:`handled`: the first SIGINT or SIGTERM raises :class:`Interrupted`
(a ``KeyboardInterrupt``) where the program is, the code on the way out cleans up (a staging
folder is removed, an earlier results folder stays as it was) and the command exits with
128 + the signal's number (130, 143) and one line. Signals after the first are ignored, so a
second Ctrl-C cannot interrupt the cleanup.

Some sections must not be interrupted half-way: a ``KeyboardInterrupt`` raised inside
``xarray.Dataset.to_netcdf`` can leave a lock held that the clean-up then waits for forever, and
one between the two renames of a folder swap would leave no folder at all. They run inside
:func:`deferred`: a signal that arrives there is held and raised as :class:`Interrupted` when the
section ends (whole), so the clean-up sees a finished write or none.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["HANDLED_SIGNALS", "Interrupted", "deferred", "handled", "raised_signal"]

HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """A handled signal stopped the program; ``exit_status`` is 128 + its number."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        self.signal_name = signal.Signals(self.signum).name
        super().__init__(f"interrupted by {self.signal_name}")

    @property
    def exit_status(self) -> int:
        """The shell's convention for a program stopped by this signal: 130 (SIGINT), 143."""
        return 128 + self.signum


class _State:
    """What the handler knows: whether a section defers signals, and what has arrived."""

    depth = 0  # nesting of deferred sections
    pending: int | None = None  # a signal that arrived inside a deferred section
    stopping = False  # an Interrupted was raised: later signals are ignored
    raised: int | None = None  # the signal of the Interrupted raised in this handled block


def _on_signal(signum: int, frame: object) -> None:
    if _State.stopping or _State.pending is not None:
        return  # already stopping: the first signal decides, the clean-up runs undisturbed
    if _State.depth:
        _State.pending = signum
        return
    _State.stopping = True
    _State.raised = signum
    raise Interrupted(signum)


def raised_signal() -> int | None:
    """The signal whose :class:`Interrupted` the handler raised in the current :func:`handled`
    block, if any: what to report when the exception that reaches the command is another one.
    A C extension that meets the ``KeyboardInterrupt`` turns it into its own error: NumPy,
    interrupted while it imports ``datetime``, raises ``ImportError: PyCapsule_Import could not
    import module "datetime"``.

    Examples
    --------
    >>> with handled():
    ...     print(raised_signal())
    None
    """
    return _State.raised


def _install() -> dict[int, object]:
    """Put :func:`_on_signal` on the handled signals; return the handlers it replaced.

    Only the main thread may set handlers; elsewhere nothing changes. A signal the process
    ignores stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        return {}
    replaced = {}
    for signum in HANDLED_SIGNALS:
        previous = signal.getsignal(signum)
        if previous not in (_on_signal, signal.SIG_IGN):
            replaced[signum] = previous
            signal.signal(signum, _on_signal)
    return replaced


def _restore(replaced: dict[int, object]) -> None:
    for signum, previous in replaced.items():
        signal.signal(signum, previous)  # type: ignore[arg-type]


@contextmanager
def handled(ignore_after: bool = False) -> Iterator[None]:
    """Run the block with SIGINT and SIGTERM raising :class:`Interrupted`; restore after.

    Used around a whole command (``formation-dfd``'s ``main``). Outside the main thread the
    block runs with the handlers it has.

    Parameters
    ----------
    ignore_after : bool
        Leave the signals ignored after the block instead of restoring the earlier handlers:
        for a process that exits next, where a late signal would otherwise raise during the
        interpreter's shutdown (and print a traceback).
    """
    _State.stopping, _State.pending, _State.raised = False, None, None
    replaced = _install()
    try:
        yield
    finally:
        if ignore_after:
            for signum in replaced:
                signal.signal(signum, signal.SIG_IGN)
        else:
            _restore(replaced)
        if replaced:
            _State.stopping, _State.pending, _State.raised = False, None, None


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends, then raise :class:`Interrupted`.

    Inside :func:`handled` this uses its handler; elsewhere (the Python API) it installs one for
    the block and restores the earlier handlers before raising, so a library user's Ctrl-C
    still stops the program, only not half-way through the block. Nested blocks defer to the
    outermost.
    """
    replaced = _install() if _State.depth == 0 else {}
    _State.depth += 1
    try:
        yield
    finally:
        _State.depth -= 1
        if _State.depth == 0:
            _restore(replaced)
            signum, _State.pending = _State.pending, None
            if signum is not None:
                # With our handler still in place (inside `handled`) later signals are
                # ignored; with the caller's restored, they act as the caller set them.
                _State.stopping = signal.getsignal(signum) is _on_signal
                _State.raised = signum
                raise Interrupted(signum)
