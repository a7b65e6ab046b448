"""The compiled kernels' cache follows every source file of the package, not only its own.

Numba checks a cached function against its own file; the fleet loop inlines functions from
other modules, so without ``formation_dfd.compiled``'s locators an edit of (say) the guidance
laws would leave the cached loop running the old law.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest
from numba.core.caching import NullCache

from formation_dfd import compiled
from formation_dfd.simulation import kernel


def test_fingerprint_changes_with_any_file_and_only_then(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    first = compiled.source_fingerprint(tmp_path)
    assert compiled.source_fingerprint(tmp_path) == first
    (tmp_path / "sub" / "b.py").write_text("y = 3\n")
    second = compiled.source_fingerprint(tmp_path)
    assert second != first
    (tmp_path / "c.py").write_text("")
    assert compiled.source_fingerprint(tmp_path) != second


def test_package_kernels_use_the_package_stamp_and_others_do_not():
    assert compiled.PACKAGE_STAMPED_CACHE
    locator = kernel.simulate_kernel._cache._impl._locator
    assert isinstance(locator, compiled._PackageStamp)
    assert locator.get_source_stamp() == compiled.package_fingerprint()

    @numba.njit(cache=True)
    def outside(x):
        return x + 1

    assert not isinstance(outside._cache._impl._locator, compiled._PackageStamp)


def test_loop_functions_without_a_python_entry_refuse_a_python_call_and_serve_compiled_code():
    # jit_stage and jit_internal functions have no CPython wrapper (no_cpython_wrapper): a
    # Python call would jump to no code, so it must raise instead, naming the function.
    @compiled.jit_internal
    def twice(x):
        return 2.0 * x

    @compiled.jit_inline
    def plus_one(x):
        return x + 1.0

    @compiled.jit_stage
    def stage(x):
        return plus_one(twice(x))

    @numba.njit
    def caller(x):
        return stage(x)

    assert caller(3.0) == 7.0  # compiled callers reach all three
    assert plus_one(3.0) == 4.0  # a jit_inline helper keeps its Python entry
    for refusing, name in ((twice, "twice"), (stage, "stage")):
        with pytest.raises(TypeError, match=rf"\.{name} is compiled for the fleet loop only"):
            refusing(3.0)
    # Only what Python calls is cached: the loop's entry holds its callees' machine code.
    assert isinstance(stage._cache, NullCache) and isinstance(twice._cache, NullCache)
    assert not isinstance(kernel.simulate_kernel._cache, NullCache)


def test_the_loop_stages_have_no_python_entry():
    from formation_dfd.onboard import detector

    stages = [kernel._control_all, kernel._sense_all, kernel._advance_all, kernel._record]
    for f in [*stages, kernel._guidance, detector.detect_all, detector.recover]:
        assert isinstance(f, compiled._CompiledCodeOnly), f
        assert f.targetoptions["no_cpython_wrapper"] and not f.targetoptions["_nrt"]


PROBE_A = """
from formation_dfd.compiled import jit
from formation_dfd._probe_b import inner

@jit
def outer(x):
    return inner(x) + 1.0
"""


def test_editing_an_inlined_module_recompiles_its_callers(tmp_path):
    # A copy of the package with two probe modules: outer (cached) inlines inner from another
    # file. Run, edit only inner's file, run again in a new process: the cached outer must
    # see the edit.
    root = tmp_path / "formation_dfd"
    shutil.copytree(
        Path(compiled.__file__).parent, root, ignore=shutil.ignore_patterns("__pycache__")
    )
    (root / "_probe_a.py").write_text(PROBE_A)
    probe_b = root / "_probe_b.py"
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)  # the in-tree cache beside the copied sources
    script = (
        "import formation_dfd, formation_dfd._probe_a as a\n"
        f"assert formation_dfd.__file__.startswith({str(root)!r})\n"
        "print(a.outer(1.0), sum(a.outer.stats.cache_hits.values()))\n"
    )

    def run() -> tuple[float, int]:
        out = subprocess.run(
            [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
        )
        value, hits = out.stdout.split()
        return float(value), int(hits)

    probe_b.write_text(
        "from formation_dfd.compiled import jit\n\n@jit\ndef inner(x):\n    return 2.0 * x\n"
    )
    assert run() == (3.0, 0)
    assert run() == (3.0, 1)  # unchanged sources: served from the cache
    probe_b.write_text(
        "from formation_dfd.compiled import jit\n\n@jit\ndef inner(x):\n    return 5.0 * x\n"
    )
    assert run() == (6.0, 0)  # inner's file changed: outer recompiled, not served stale


def test_compile_notice_speaks_only_while_cold():
    import io

    dispatcher = numba.njit(lambda x: x + 1.0)
    assert not compiled.cache_is_warm(dispatcher)
    stream = io.StringIO()
    with compiled.compile_notice(dispatcher, stream):
        assert dispatcher(1.0) == 2.0
    assert stream.getvalue() == compiled.COMPILE_MESSAGE + "\n"  # not a terminal: one line
    assert compiled.cache_is_warm(dispatcher)
    with compiled.compile_notice(dispatcher, stream):
        dispatcher(2.0)
    assert stream.getvalue() == compiled.COMPILE_MESSAGE + "\n"


def test_compile_notice_on_a_terminal_shows_it_is_working():
    import pty
    import select

    dispatcher = numba.njit(lambda x: x * 2.0)
    leader, follower = pty.openpty()
    with open(follower, "w", encoding="utf-8") as terminal:
        with compiled.compile_notice(dispatcher, terminal):
            dispatcher(1.0)
    shown = b""
    while select.select([leader], [], [], 1.0)[0]:  # a pty hands its output over in pieces
        shown += os.read(leader, 65536)
        if shown.endswith(b"\n"):
            break
    os.close(leader)
    shown = shown.decode()
    # Each redraw starts with a carriage return; the last one says how long it took.
    last = shown.rstrip().split("\r")[-1]
    assert shown.startswith("\r" + compiled.COMPILE_MESSAGE)
    assert last.startswith(compiled.COMPILE_MESSAGE + ": compiled in ") and last.endswith(" s")


def test_compile_for_compiles_the_signature_the_call_uses():
    from formation_dfd.scenarios import load_scenario
    from formation_dfd.simulation.engine import simulate

    simulate(load_scenario("paper").override(n_vehicles=2, duration=1.0, faults=[]))
    # compile_for ran before the clock; had it compiled another signature than the call's,
    # the call would have compiled a second one (inside the timed loop).
    assert len(kernel.simulate_kernel.overloads) == 1

    dispatcher = numba.njit(lambda a, b: a[0] + b)
    args = (np.zeros(3), 1)
    compiled.compile_for(dispatcher, args)
    dispatcher(*args)
    # One compilation, compile_for's; the call found it.
    assert len(dispatcher.overloads) == 1 and sum(dispatcher.stats.cache_misses.values()) == 1


def test_warm_cache_is_read_from_disk_in_a_fresh_process(tmp_path):
    from formation_dfd.scenarios import load_scenario
    from formation_dfd.simulation.engine import simulate

    simulate(load_scenario("paper").override(n_vehicles=2, duration=1.0, faults=[]))
    probe = (
        "from formation_dfd.compiled import cache_is_warm\n"
        "from formation_dfd.simulation import kernel\n"
        "print(cache_is_warm(kernel.simulate_kernel))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(compiled.__file__).parents[1])}

    def warm(extra: dict[str, str]) -> str:
        out = subprocess.run(
            [sys.executable, "-c", probe],
            env={**env, **extra},
            capture_output=True,
            text=True,
            check=True,
        )
        return out.stdout.strip()

    assert warm({}) == "True"  # the cache this process wrote (or loaded)
    assert warm({"NUMBA_CACHE_DIR": str(tmp_path)}) == "False"  # an empty cache


def test_an_index_that_names_a_moved_module_is_a_cold_cache_for_this_package_only(tmp_path):
    # After a module of the package is moved, an old index's pickled signature types name a
    # module that no longer exists: unpickling raises before Numba checks the stamp. Ours is
    # then read as empty (stale by construction: its stamp cannot be the current sources');
    # another package's index fails as Numba makes it fail.
    import pickle
    import sys
    import types

    import numba
    import pytest
    from numba.core import caching

    gone = types.ModuleType("formation_dfd_moved_away")

    class Gone:
        pass

    Gone.__module__ = gone.__name__
    Gone.__qualname__ = "Gone"
    gone.Gone = Gone
    sys.modules[gone.__name__] = gone
    try:
        payload = pickle.dumps(("old stamp", {Gone(): "overload"}))
    finally:
        del sys.modules[gone.__name__]
    for name in ("ours", "theirs"):
        (tmp_path / f"{name}.nbi").write_bytes(pickle.dumps(numba.__version__) + payload)
    ours = caching.IndexDataCacheFile(str(tmp_path), "ours", compiled.package_fingerprint())
    assert ours._load_index() == {}
    theirs = caching.IndexDataCacheFile(str(tmp_path), "theirs", "someone else")
    with pytest.raises(ModuleNotFoundError):
        theirs._load_index()
