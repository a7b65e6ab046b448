"""The loop's first compilation shared with a forked child: the same loop, found in the cache.

The child compiles the stages of ``kernel.STAGES_CACHED`` into Numba's disk cache while the
parent compiles the others; the parent's loop must then load those from the cache, not
compile them again (else the fork saved nothing), with each stage compiled for exactly the
signature the loop calls it with (else the ahead-of-time compilation is wasted work), and the
run must be the one compiled without a fork, bit for bit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import kernel

# In a fresh interpreter with an empty cache: compile (fork or not), fly, report.
PROBE = r"""
import hashlib, json, sys
from dataclasses import fields
import formation_dfd.simulation.engine as engine
from formation_dfd.onboard import detector
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import kernel
from formation_dfd.simulation.compile_loop import compile_loop

fork = sys.argv[1] == "fork"
engine.compile_loop = lambda args: compile_loop(args, fork=fork)
result = engine.simulate(load_scenario("paper").override(duration=160.0))
h = hashlib.sha256(result.time.tobytes())
for f in fields(result.traces):
    h.update(getattr(result.traces, f.name).tobytes())
stages = [kernel._sense_all, detector.detect_all, kernel._control_all, kernel._record]
stages.append(kernel._advance_all)
print(json.dumps({
    "traces": h.hexdigest(),
    "alarms": [[a.watcher, a.watched, a.time_s] for a in result.detection.alarms],
    "overloads": {s.py_func.__name__: len(s.overloads) for s in stages},
    "from_cache": {s.py_func.__name__: sum(s.stats.cache_hits.values()) for s in stages},
}))
"""


def probe(mode: str, cache_dir) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    out = subprocess.run(
        [sys.executable, "-c", PROBE, mode], env=env, capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX fork")
def test_a_forked_compilation_gives_the_loop_compiled_alone(tmp_path):
    forked = probe("fork", tmp_path / "forked")
    alone = probe("alone", tmp_path / "alone")
    assert forked["traces"] == alone["traces"]
    assert forked["alarms"] == alone["alarms"] and forked["alarms"]  # the faults are found
    # Every stage compiled once, for the loop's own signature, fork or not.
    assert set(forked["overloads"].values()) == set(alone["overloads"].values()) == {1}
    cached = {s.py_func.__name__ for s in kernel.STAGES_CACHED}
    assert {name for name, hits in forked["from_cache"].items() if hits} == cached
    assert not any(alone["from_cache"].values())


def test_stage_signatures_refuse_arguments_that_are_not_the_loops():
    with pytest.raises(ValueError, match="simulate_kernel takes 29 arguments after k_end: 3"):
        kernel.stage_signatures((1, 2, 3))


def test_every_cached_stage_is_one_the_loop_calls():
    # stage_signatures lists what the loop calls; a cached stage outside it would never be
    # compiled by the child for the loop's signature.
    from formation_dfd.simulation.engine import prepare  # noqa: F401 - the loop's module ready

    names = {s.py_func.__name__ for s in kernel.STAGES_CACHED}
    source = kernel.simulate_kernel.py_func.__code__.co_names
    assert names <= set(source)
    assert load_scenario("paper").detection.enabled  # the paper run exercises both
