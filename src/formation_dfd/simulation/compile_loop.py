"""The fleet loop's first compilation, shared with a second process where there is a core for it.

Compiling :func:`~formation_dfd.simulation.kernel.simulate_kernel` for the first time is mostly
Numba typing and lowering each of its stages, one after the other, on one core. The stages are
independent functions (``compiled.jit_stage``), so on a machine with a second free core
(:func:`formation_dfd.forking.can_fork`) :func:`compile_loop` forks: the child compiles the
detectors' stage (``onboard.detector.detect_all``, a third of the work) and writes it to
Numba's disk cache, while this process compiles the other stages; then this process compiles
the loop itself, which finds the detectors' stage in the cache (same signature, same machine
code) instead of compiling it again. If the child fails or is killed, the loop compiles the
stage itself, as it does without a fork: the machine code, and so every result, is the same.
"""

from __future__ import annotations

from collections.abc import Sequence

from formation_dfd.compiled import cache_is_warm, compile_for
from formation_dfd.forking import Child, can_fork
from formation_dfd.simulation import kernel

__all__ = ["compile_loop"]


def compile_loop(args: Sequence[object], fork: bool | None = None) -> None:
    """Compile :func:`kernel.simulate_kernel` for ``args`` (its arguments after ``k_start`` and
    ``k_end``), or load it from the cache.

    ``fork``: share a cold compilation with a forked child (default:
    :func:`formation_dfd.forking.can_fork`); a warm cache is only loaded.
    """
    loop = kernel.simulate_kernel
    whole = (0, 0, *args)
    if fork is None:
        fork = can_fork()
    if not fork or cache_is_warm(loop):
        compile_for(loop, whole)
        return
    stages = kernel.stage_signatures(tuple(args))
    theirs = [(stage, sig) for stage, sig in stages if stage in kernel.STAGES_CACHED]
    mine = [(stage, sig) for stage, sig in stages if stage not in kernel.STAGES_CACHED]

    def child_share(report) -> None:
        for k, (stage, sig) in enumerate(theirs):
            stage.compile(sig)  # to the disk cache, where this process's loop will find it
            report(k)

    with Child(child_share):
        for stage, sig in mine:
            stage.compile(sig)
    compile_for(loop, whole)
