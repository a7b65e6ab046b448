"""SIGINT and SIGTERM at random moments: stop, clean up, one line, exit 128 + the signal.

Real signals (``os.kill``) at seeded random moments, each run under a timeout so that a
deadlock (as in xarray's lock inside ``to_netcdf``) fails instead of hanging:

- many moments in one process (``main(argv)`` called again and again, a thread sends the
  signal): half anywhere in the run, half in the window in which the folder (mostly
  ``traces.nc``) is written, whose length is measured first;
- a few through the real console script: during start-up (once the handlers are in place,
  seen in ``/proc/PID/status``), during the simulation and during the write.

After each: exit 130 (SIGINT) or 143 (SIGTERM) with one line and no traceback, the earlier
results folder byte for byte as it was, and no staging, lock or moved-aside folder left.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import formation_dfd
from formation_dfd.interrupts import Interrupted, deferred, handled

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="reads /proc/PID/status; POSIX signals"
)

# 30 vehicles for 120 s: a 12 MB traces.nc, written in under 0.1 s on an idle machine, a 0.2 s loop.
RUN = ["run", "paper", "--vehicles", "30", "--duration", "120", "--no-fault", "--no-figures"]
FOLDER = [".formation-dfd.json", "scenario.json", "summary.json", "traces.nc"]
SIGNALS = {signal.SIGINT: 130, signal.SIGTERM: 143}
ENV = {
    **os.environ,
    "PYTHONPATH": os.pathsep.join(
        [str(Path(formation_dfd.__file__).parents[1]), os.environ.get("PYTHONPATH", "")]
    ),
}

# Runs in a fresh interpreter: calibrates the timeline, then interrupts main() n times.
IN_PROCESS = r"""
import contextlib, faulthandler, io, json, os, random, signal, sys, threading, time
from pathlib import Path

faulthandler.dump_traceback_later(float(sys.argv[4]), exit=True)  # where a deadlock stopped
from formation_dfd.cli import main

root, rng, n = Path(sys.argv[1]), random.Random(int(sys.argv[2])), int(sys.argv[3])
run = json.loads(sys.argv[5]) + ["--out", str(root / "out")]
late = []  # signals that came after main() had returned (the run was quicker)
for s in (signal.SIGINT, signal.SIGTERM):
    signal.signal(s, lambda signum, frame: late.append(signum))


class Stamped(io.StringIO):
    # stderr lines with the time they were written, from the call's start
    def __init__(self):
        super().__init__()
        self.t0, self.lines = time.monotonic(), []

    def write(self, text):
        now = time.monotonic() - self.t0
        self.lines += [(now, line) for line in text.splitlines() if line]
        return len(text)

    def has(self, prefix):
        return any(line.startswith(prefix) for _, line in self.lines)


def call(seed, delay=None, signum=None, after=None):
    # Run main(); `delay` s after the start (or after the line `after`), send `signum`.
    err, fired, stop = Stamped(), [], threading.Event()

    def send():
        while after and not err.has(after) and not stop.wait(0.001):
            pass
        if not stop.wait(delay):
            fired.append(time.monotonic() - err.t0)
            os.kill(os.getpid(), signum)

    sender = threading.Thread(target=send) if delay is not None else None
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        if sender:
            sender.start()
        status = main([*run, "--seed", str(seed)])
        stop.set()
        if sender:
            sender.join()
    return status, err.lines, (fired or [None])[0]


def at(lines, prefix):
    return next(t for t, line in lines if line.startswith(prefix))


def phase(lines, sent):
    # 0 start-up, 1 simulation, 2 summary and headline, 3 writing the folder
    return sum(any(l.startswith(p) and t < sent for t, l in lines) for p in MARKS)


MARKS = ("simulating", "done in", "leader:")


def snapshot():
    out = root / "out"
    return {p.name: p.read_bytes() if p.suffix == ".json" else p.stat().st_size
            for p in sorted(out.iterdir())} if out.exists() else None


started = time.monotonic()
windows = []
for seed in (0, 1, 2):  # the first call imports and loads the loop; the others time it
    status, lines, _ = call(seed)
    assert status == 0, lines
    windows.append((at(lines, "leader:"), at(lines, "results written")))
# The write window is the shorter of the two timed calls': one of them can take a pause (a
# collection, the machine's load) that the trials' writes do not, and signals aimed past
# the end of their write arrive after main() has returned (a CI run once saw 6 of 7 so).
write = min(windows[1:], key=lambda w: w[1] - w[0])
total = lines[-1][0]
trials = []
for k in range(n):
    signum = rng.choice([signal.SIGINT, signal.SIGTERM])
    after = "leader:" if k % 2 else None  # the headline's last line, just before the save
    delay = rng.uniform(0.0, write[1] - write[0]) if after else rng.uniform(0.0, total)
    before, late[:] = snapshot(), []
    status, lines, sent = call(k + 2, delay, signum, after)
    trials.append({
        "signal": int(signum), "delay": delay, "sent": sent, "status": status,
        "phase": None if sent is None else phase(lines, sent), "late": bool(late),
        "lines": [l for _, l in lines],
        "unchanged": snapshot() == before, "folder": sorted(snapshot() or {}),
        "left": sorted(p.name for p in root.iterdir() if p.name != "out"),
    })
print(json.dumps({"write_s": write, "total_s": total, "trials": trials,
                  "wall_s": time.monotonic() - started}))
"""


def test_deferred_holds_a_signal_to_the_end_of_its_block_and_restores_the_handlers():
    # The Python API, outside any command: a library user's Ctrl-C still stops the program.
    before = signal.getsignal(signal.SIGINT)
    steps = []
    with pytest.raises(Interrupted) as stopped:
        with deferred():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # let the handler run (it runs between bytecodes)
                time.sleep(0.0001)
            steps.append("block finished")
    assert steps == ["block finished"]
    assert stopped.value.exit_status == 130 and stopped.value.signal_name == "SIGINT"
    assert signal.getsignal(signal.SIGINT) is before
    # A signal the process ignores stays ignored.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        with deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def test_inside_handled_the_first_signal_decides_and_later_ones_are_ignored():
    with pytest.raises(Interrupted) as stopped, handled():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):
                time.sleep(0.0001)
        finally:  # the clean-up, which a second signal must not interrupt
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(100):
                time.sleep(0.0001)
    assert stopped.value.exit_status == 143


def test_a_signal_turned_into_another_error_on_its_way_still_ends_as_interrupted(
    monkeypatch, capsys
):
    # Seen in a clean-clone CI run: SIGINT at start-up, while NumPy imported datetime, came
    # out as "ImportError: PyCapsule_Import could not import module "datetime"" and a
    # traceback (exit 1). The command must still end with its one line and 130.
    import argparse

    import formation_dfd.cli as cli

    def interrupted_import(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # the handler runs between bytecodes
                time.sleep(0.0001)
        except KeyboardInterrupt:
            raise ImportError('PyCapsule_Import could not import module "datetime"') from None
        return 0

    def parser(commands):
        p = argparse.ArgumentParser(prog="formation-dfd")
        p.set_defaults(handler=interrupted_import)
        return p

    monkeypatch.setattr(cli, "build_parser", parser)
    assert cli.main([]) == 130
    err = capsys.readouterr().err
    assert err == (
        "formation-dfd: interrupted by SIGINT; stopped, nothing written (an earlier output "
        "folder is untouched)\n"
    )
    # An error that no signal caused is still the error it is.
    monkeypatch.setattr(
        cli, "build_parser", lambda commands: _raising_parser(ImportError("no module x"))
    )
    with pytest.raises(ImportError, match="no module x"):
        cli.main([])


def _raising_parser(error: Exception):
    import argparse

    def handler(args):
        raise error

    p = argparse.ArgumentParser(prog="formation-dfd")
    p.set_defaults(handler=handler)
    return p


@pytest.fixture(scope="module")
def earlier_folder(tmp_path_factory) -> Path:
    """A results folder of an earlier run, to be left as it was (compiles the loop first)."""
    from formation_dfd.cli import main

    out = tmp_path_factory.mktemp("earlier") / "out"
    assert main([*RUN, "--duration", "20", "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_signals_at_random_moments_in_process(tmp_path, earlier_folder):
    shutil.copytree(earlier_folder, tmp_path / "out")
    timeout = 60.0
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            IN_PROCESS,
            str(tmp_path),
            "20261215",
            "14",
            str(timeout - 5),
            json.dumps(RUN),
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout)
    print({k: v for k, v in report.items() if k != "trials"})
    phases = [0, 0, 0, 0]  # start-up, simulation, summary and headline, writing
    written = 0
    for trial in report["trials"]:
        assert trial["left"] == [], trial  # no .out.tmp-*, .out.old-*, .out.lock
        if trial["sent"] is None or trial["late"]:
            # The run ended first: a new folder, whole.
            assert trial["status"] == 0 and trial["folder"] == FOLDER, trial
            continue
        phases[trial["phase"]] += 1
        assert trial["status"] == SIGNALS[trial["signal"]], trial
        assert trial["lines"][-1].startswith("formation-dfd run: interrupted by SIG"), trial
        assert sum("interrupted" in line for line in trial["lines"]) == 1, trial
        assert not any("Traceback" in line for line in trial["lines"]), trial
        if "was written whole" in trial["lines"][-1]:  # the signal came after the swap
            assert trial["folder"] == FOLDER and not trial["unchanged"], trial
            written += 1
        else:
            assert trial["unchanged"], trial  # the earlier folder, byte for byte
    # 5 of the 10 signals are sent inside the write window: count where they landed.
    assert phases[3] >= 3, (phases, report["write_s"])
    print(f"{phases=}, {written} after the folder was written, write window {report['write_s']}")


def console_script() -> list[str]:
    script = Path(sysconfig.get_path("scripts")) / "formation-dfd"
    if script.exists():
        return [str(script)]
    found = shutil.which("formation-dfd")
    if found is None:
        pytest.skip("the formation-dfd console script is not installed")
    return [found]


def handles_sigterm(pid: int) -> bool:
    """Whether the process catches SIGTERM (Python does not by default: our handler is in)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = next(line for line in status.splitlines() if line.startswith("SigCgt:"))
    return bool(int(caught.split()[1], 16) >> (signal.SIGTERM - 1) & 1)


def wait_for_line(proc: subprocess.Popen, prefix: str, lines: list[str]) -> None:
    for line in proc.stderr:
        lines.append(line.rstrip("\n"))
        if line.startswith(prefix):
            return
    raise AssertionError(f"no line {prefix!r} in {lines}")


def interrupt_console_run(out: Path, moment: str, signum: int, seed: int) -> list[str]:
    """Start the console script writing ``out``, signal it at ``moment``; its stderr lines."""
    rng = random.Random(f"{moment}-{seed}")
    proc = subprocess.Popen(
        [*console_script(), *RUN, "--seed", str(seed), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    lines: list[str] = []
    try:
        if moment == "start-up":
            deadline = time.monotonic() + 60
            while not handles_sigterm(proc.pid) and time.monotonic() < deadline:
                time.sleep(0.002)
            time.sleep(rng.uniform(0.0, 0.3))  # imports, parsing, the scenario, the checks
        elif moment == "simulation":
            wait_for_line(proc, "simulating", lines)
            time.sleep(rng.uniform(0.0, 0.2))  # importing Numba, loading and running the loop
        else:
            wait_for_line(proc, "leader:", lines)  # the last line before the folder is written
            # From that line to the exit: about 0.11 s on an idle machine (the 12 MB traces.nc,
            # the swap, the summary), longer when loaded. A signal in the first 0.05 s lands
            # in the write or just after the swap, never after main() has returned.
            time.sleep(rng.uniform(0.0, 0.05))
        os.kill(proc.pid, signum)
        _, rest = proc.communicate(timeout=60)
    finally:
        proc.kill()
    return [*lines, *rest.splitlines(), f"exit {proc.returncode}"]


def test_console_script_stops_cleanly(tmp_path, earlier_folder):
    moments = {"start-up": signal.SIGINT, "simulation": signal.SIGTERM, "writing": signal.SIGINT}
    before = {p.name: p.read_bytes() for p in earlier_folder.iterdir()}
    for moment in moments:
        shutil.copytree(earlier_folder, tmp_path / moment / "out")
    with ThreadPoolExecutor(len(moments)) as pool:  # three at once: the machine is shared
        ended = {
            moment: pool.submit(interrupt_console_run, tmp_path / moment / "out", moment, sig, 7)
            for moment, sig in moments.items()
        }
    for moment, signum in moments.items():
        *lines, status = ended[moment].result()
        out = tmp_path / moment / "out"
        assert status == f"exit {SIGNALS[signum]}", (moment, lines)
        # Before the parser has read the command (start-up), the line names the program alone.
        last = re.match(rf"formation-dfd( run)?: interrupted by {signum.name}; stopped", lines[-1])
        assert last, (moment, lines)
        assert not any("Traceback" in line for line in lines), (moment, lines)
        if "written whole" in lines[-1]:  # the signal came after the swap
            assert sorted(p.name for p in out.iterdir()) == FOLDER
        else:
            assert {p.name: p.read_bytes() for p in out.iterdir()} == before, moment
        assert [p.name for p in out.parent.iterdir()] == ["out"], moment


# A run the loop takes over an hour to fly (9 vehicles, 1e7 s), its traces small.
LONG_RUN = 'name = "long"\nduration = 1e7\nrecord_interval = 1000.0\n'


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_long_run_stops_within_a_second_of_the_signal(tmp_path, earlier_folder, signum):
    # The compiled loop flies in chunks of about 0.05 s and Python runs between them, so the
    # handler acts at once (earlier_folder has compiled the loop: the cache is warm). The run
    # is signalled once it shows its progress (after PROGRESS_AFTER_S = 3 s of flight).
    import queue
    import threading

    scenario = tmp_path / "long.toml"
    scenario.write_text(LONG_RUN)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [*console_script(), "run", str(scenario), "--out", str(out), "--no-figures"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    lines: queue.Queue[str] = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(x.rstrip("\n")) for x in proc.stderr])
    reader.start()
    seen: list[str] = []
    try:
        deadline = time.monotonic() + 60
        while not any(x.startswith("simulated ") for x in seen):
            seen.append(lines.get(timeout=max(deadline - time.monotonic(), 0.01)))
        sent = time.monotonic()
        os.kill(proc.pid, signum)
        proc.wait(timeout=30)
        took = time.monotonic() - sent
        stdout = proc.stdout.read()
    finally:
        proc.kill()
        reader.join()
        proc.stdout.close()
        proc.stderr.close()
        proc.wait()
    while not lines.empty():
        seen.append(lines.get())
    assert proc.returncode == SIGNALS[signum], seen
    assert took < 1.5, (took, seen)
    assert seen[-1].startswith(f"formation-dfd run: interrupted by {signum.name}; stopped, "), seen
    assert not any("Traceback" in line for line in seen), seen
    assert stdout == ""  # no JSON: the run did not end
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]  # nothing written
    print(f"{signum.name}: exited {took:.2f} s after the signal; stderr {seen}")
