"""A run flown in chunks (engine.fly) is the run flown in one call, bit for bit; the progress line.

The compiled loop keeps everything a run carries in the arrays it is given (the random
generator's state, sample-and-hold counters, recording index, re-link cursor, detector rings,
DFS stamps, locked forces), so splitting the steps into calls must change nothing. Chunks of
7 steps fall across every period of the loop (sensors, recording, plan look-up, trig resync,
the detectors' window).
"""

from __future__ import annotations

import io
import math
from dataclasses import fields

import numpy as np
import pytest

from formation_dfd.cli.run import PROGRESS_AFTER_S, PROGRESS_EVERY_S, ProgressLine
from formation_dfd.results.result import SimulationResult
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import engine


def assert_same_bits(a: SimulationResult, b: SimulationResult) -> None:
    """Every trace, time, status and detection record identical, byte for byte."""
    assert (a.status, a.nan_vehicle, a.nan_time) == (b.status, b.nan_vehicle, b.nan_time)
    assert a.time.tobytes() == b.time.tobytes()
    for f in fields(a.traces):
        x, y = getattr(a.traces, f.name), getattr(b.traces, f.name)
        assert (x.dtype, x.shape) == (y.dtype, y.shape), f.name
        assert x.tobytes() == y.tobytes(), f.name
    assert (a.detection is None) == (b.detection is None)
    if a.detection is not None:
        assert a.detection.alarms == b.detection.alarms
        assert a.detection.recoveries == b.detection.recoveries
        assert (a.detection.alarms_lost, a.detection.recoveries_lost) == (
            b.detection.alarms_lost,
            b.detection.recoveries_lost,
        )


@pytest.fixture(scope="module")
def eventful():
    """Five vehicles for 30 s with everything that carries state from step to step: scheduled
    re-links, a lock-in-place (a held force), a hardover that the detectors (analytic
    thresholds) see, recoveries (DFS stamps), one refused for a cycle."""
    return load_scenario("paper").override(
        n_vehicles=5,
        duration=30.0,
        faults=[
            {"vehicle": 4, "time": 20.0, "kind": "hardover", "motor": 1},
            {"vehicle": 5, "time": 8.0, "kind": "lock_in_place", "motor": 2},
        ],
        relinks=[
            {"time": 5.0, "vehicle": 4, "sense": [1]},
            {"time": 6.0, "vehicle": 2, "sense": [4]},
        ],
        detection={"enabled": True, "thresholds": "analytic", "evaluation": "rms"},
    )


def test_a_run_flown_in_many_small_chunks_is_the_one_call_run_bit_for_bit(eventful):
    steps = round(eventful.duration / eventful.dt) + 1
    whole = engine.simulate(eventful, seed=3, chunk_steps=steps)  # one call
    chunked = engine.simulate(eventful, seed=3, chunk_steps=7)
    assert_same_bits(whole, chunked)
    assert_same_bits(whole, engine.simulate(eventful, seed=3))  # sized by wall time
    # The run exercises what it should: alarms, recoveries, one refused for a cycle.
    assert whole.detection is not None and whole.detection.alarms
    assert any(r.outcome == "orphan_cycle" for r in whole.detection.recoveries)
    summary = {k: v for k, v in whole.summary().items() if k != "wall_time_s"}
    assert summary == {k: v for k, v in chunked.summary().items() if k != "wall_time_s"}


def not_a_number(t: float, nominal: float, vehicle: int, motor: int) -> float:
    """A user fault that breaks the run: NaN force."""
    return math.nan


def test_a_run_that_breaks_stops_at_the_same_step_in_chunks():
    scenario = load_scenario("paper").override(
        n_vehicles=4, duration=3.0, faults=[{"vehicle": 2, "time": 1.0, "kind": "user"}]
    )
    whole = engine.simulate(scenario, user_fault=not_a_number, chunk_steps=10**6)
    chunked = engine.simulate(scenario, user_fault=not_a_number, chunk_steps=3)
    assert whole.status == "nan_value" and whole.nan_time == pytest.approx(1.01)
    assert_same_bits(whole, chunked)


def test_fly_reports_progress_between_chunks_and_checks_its_chunk():
    scenario = load_scenario("paper").override(n_vehicles=2, duration=1.0, faults=[])
    seen: list[tuple[int, int]] = []
    engine.simulate(scenario, progress=lambda k, total: seen.append((k, total)), chunk_steps=30)
    assert seen == [(k, 101) for k in range(0, 101, 30)]  # at the start, then between chunks
    with pytest.raises(ValueError, match="chunk_steps must be >= 1"):
        engine.simulate(scenario, chunk_steps=0)


def test_a_signal_during_a_call_of_the_compiled_loop_acts_after_it_returns(monkeypatch):
    # Numba's wrapper runs Python while it unboxes the loop's arguments (the first-class
    # function of a user fault); a handler raising there crashed the process (SIGSEGV). The
    # stand-in loop signals itself, then runs Python: the handler must wait for its return.
    import os
    import signal

    from formation_dfd.interrupts import Interrupted, handled

    real = engine.kernel.simulate_kernel
    calls: list[str] = []

    class LoopThatIsSignalled:
        def __getattr__(self, name):  # compiling and the cache check: the real dispatcher's
            return getattr(real, name)

        def __call__(self, k_start, k_end, *args):
            calls.append("entered")
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # bytecodes: where a handler that is not held would raise
                pass
            calls.append("returned")
            return real(k_start, k_end, *args)

    monkeypatch.setattr(engine.kernel, "simulate_kernel", LoopThatIsSignalled())
    scenario = load_scenario("paper").override(n_vehicles=2, duration=1.0, faults=[])
    with handled(), pytest.raises(Interrupted) as stopped:
        engine.simulate(scenario, chunk_steps=30)
    assert calls == ["entered", "returned"]  # the first call ended whole, no second began
    assert stopped.value.exit_status == 143


def test_chunks_are_sized_by_wall_time():
    target = engine.CHUNK_WALL_S
    assert engine._next_chunk(1000, target) == 1000  # on target: kept
    assert engine._next_chunk(1000, 2 * target) == 500
    assert engine._next_chunk(1000, target / 100) == 4000  # grows at most fourfold a call
    assert engine._next_chunk(1000, 0.0) == 4000
    assert engine._next_chunk(1, 10.0) == 1  # never below one step


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def feed(line: ProgressLine, clock: FakeClock, times: list[float], total: int = 1000) -> None:
    """Call ``line`` at wall times ``times`` (s from the start), the run linear in them."""
    for t in times:
        clock.now = 100.0 + t
        line(round(total * t / times[-1]) if times[-1] else 0, total)


def test_progress_line_is_silent_for_a_short_run():
    clock, out = FakeClock(), Terminal()
    with ProgressLine(300.0, out, clock) as line:
        feed(line, clock, [0.0, 0.5, 1.0, PROGRESS_AFTER_S - 0.1])
    assert out.getvalue() == ""


def test_progress_line_redraws_in_place_on_a_terminal_and_is_erased_at_the_end():
    clock, out = FakeClock(), Terminal()
    with ProgressLine(1e7, out, clock) as line:
        feed(line, clock, [0.0, *np.arange(PROGRESS_AFTER_S, 10.0, 0.05)])
    shown = out.getvalue()
    assert "\n" not in shown  # nothing scrolls
    draws = shown.split("\r")[1:]
    assert 20 < len(draws) < 40  # at most every PROGRESS_REDRAW_S (0.2 s) over 7 s
    assert draws[0].startswith("simulated 3") and " s of 1e+07 s (" in draws[0]
    assert draws[0].endswith("\x1b[K") and "left" in draws[0]
    assert draws[-1] == "\x1b[K"  # erased: the lines after it say how the run ended


def test_progress_line_elsewhere_is_a_line_every_few_seconds():
    clock, out = FakeClock(), io.StringIO()
    with ProgressLine(600.0, out, clock) as line:
        feed(line, clock, [0.0, *np.arange(PROGRESS_AFTER_S, 20.0, 0.05)])
    lines = out.getvalue().splitlines()
    assert len(lines) == math.ceil((20.0 - PROGRESS_AFTER_S) / PROGRESS_EVERY_S)
    assert lines[0] == "simulated 90.0 s of 600 s (15.0 %) in 3 s, about 17 s left"
    assert "\r" not in out.getvalue() and "\x1b" not in out.getvalue()
