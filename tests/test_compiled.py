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
