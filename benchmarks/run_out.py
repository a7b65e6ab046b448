"""Benchmark of ``formation-dfd run paper --out DIR``: what writing the results folder costs.

Run ``python benchmarks/run_out.py`` (``--repeats N``, default 3; ``--json PATH`` to write the
figures; ``--no-fault-only`` for the fault-free run alone). It prints, for the paper run without
its faults (``--no-fault``) and with them:

* the whole command as fresh processes (``python -m formation_dfd.cli run paper ...``, what the
  console script runs): without ``--out``, with ``--out DIR --no-figures`` and with ``--out DIR``,
  interleaved so that all three see the same load on a shared machine; best and median of the
  repeats, and the ratio of ``--out DIR`` to the run without it;
* the same command taken apart, in a fresh process per repeat, step by step as
  ``run_from_args`` and ``SimulationResult.save`` take them: the interpreter's start (a
  ``python -c pass``), the imports the command needs before it flies, the flight (of which the
  compiled loop itself), the summary, ``summary.json`` and ``scenario.json``, ``traces.nc``
  (building and writing; the library imports it needs are shown apart) and every figure, its
  drawing (the ``plot_*`` function) and its saving (``savefig``). Best of the repeats, step by
  step; the figures' first one pays Matplotlib's one-off font and mathtext set-up.

Times are wall-clock seconds on whatever else the machine runs: the load average is printed
with them. The loop's Numba cache is filled by one run before any clock starts. A benchmark,
not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import builtins
import functools
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

SRC = [Path(__file__).resolve().parents[1] / "src"]  # the sources timed (--src)


# ---------------------------------------------------------------------------- whole commands
def _measure(argv: list[str], cwd: Path, env: dict[str, str]) -> float:
    """Wall time (s) of one fresh process, which must succeed."""
    start = time.perf_counter()
    subprocess.run(
        argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, check=True, stderr=subprocess.DEVNULL
    )
    return time.perf_counter() - start


def _env() -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(SRC[0]), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path}


def commands(fault: bool) -> dict[str, list[str]]:
    """Label -> argv of the whole commands timed for one scenario variant."""
    cli = [sys.executable, "-m", "formation_dfd.cli", "run", "paper"]
    if not fault:
        cli.append("--no-fault")
    return {
        "python -c pass": [sys.executable, "-c", "pass"],
        "no --out": cli,
        "--out --no-figures": [*cli, "--out", "bare", "--no-figures"],
        "--out": [*cli, "--out", "full"],
    }


def whole(fault: bool, repeats: int) -> dict[str, dict[str, float]]:
    """Best and median wall time of each command, interleaved."""
    env = _env()
    argvs = commands(fault)
    samples: dict[str, list[float]] = {name: [] for name in argvs}
    with tempfile.TemporaryDirectory(prefix="run-out-") as tmp:
        _measure(argvs["no --out"], Path(tmp), env)  # fill the Numba cache
        for _ in range(repeats):
            for name, argv in argvs.items():
                samples[name].append(_measure(argv, Path(tmp), env))
    return {
        name: {"best_s": min(s), "median_s": statistics.median(s)} for name, s in samples.items()
    }


# ---------------------------------------------------------------------------- steps
class _ImportClock:
    """Seconds spent in imports that load new modules, outermost import only, per step."""

    def __init__(self) -> None:
        self.spent = 0.0
        self._depth = 0

    def _timed(self, load):
        @functools.wraps(load)
        def wrapper(*args, **kwargs):
            self._depth += 1
            before = len(sys.modules)
            start = time.perf_counter()
            try:
                return load(*args, **kwargs)
            finally:
                self._depth -= 1
                if self._depth == 0 and len(sys.modules) != before:
                    self.spent += time.perf_counter() - start

        return wrapper

    def install(self) -> None:
        builtins.__import__ = self._timed(builtins.__import__)
        importlib.import_module = self._timed(importlib.import_module)

    def take(self) -> float:
        spent, self.spent = self.spent, 0.0
        return spent


def _child(fault: bool, out: Path) -> dict[str, Any]:
    """One cold run of ``run paper [--no-fault] --out OUT``, timed step by step (in this process,
    which must be fresh)."""
    clock = _ImportClock()
    clock.install()
    steps: dict[str, dict[str, float]] = {}

    def record(name: str, seconds: float) -> None:
        steps[name] = {"s": seconds, "imports_s": clock.take()}

    start = time.perf_counter()
    import formation_dfd.cli
    from formation_dfd.simulation import engine, run_cli

    parser = formation_dfd.cli.build_parser(("run",))  # as main() builds it for "run"
    argv = ["run", "paper", "--out", str(out)] + ([] if fault else ["--no-fault"])
    args = parser.parse_args(argv)
    scenario = run_cli.scenario_from_args(args)
    record("imports and scenario", time.perf_counter() - start)

    start = time.perf_counter()
    result = engine.simulate(scenario)
    flight = time.perf_counter() - start
    record("flight", flight)
    steps["flight"]["loop_s"] = result.wall_time_s

    start = time.perf_counter()
    result.summary()
    record("summary (headline)", time.perf_counter() - start)

    # save(), taken apart by wrapping what it calls (the code run is the command's own)
    from formation_dfd.results import result as result_module

    cls = result_module.SimulationResult
    marks: dict[str, float] = {}
    figures: dict[str, dict[str, float]] = {}

    def wrap_method(name: str):
        original = getattr(cls, name)

        @functools.wraps(original)
        def wrapper(self, *a, **k):
            begin = time.perf_counter()
            try:
                return original(self, *a, **k)
            finally:
                marks[name] = marks.get(name, 0.0) + time.perf_counter() - begin

        setattr(cls, name, wrapper)

    for name in ("summary", "plot"):
        wrap_method(name)

    def wrap_plot_module(module):
        for name in dir(module):
            if name.startswith("plot_"):
                original = getattr(module, name)

                def wrapper(*a, _original=original, _name=name[5:], **k):
                    begin = time.perf_counter()
                    try:
                        return _original(*a, **k)
                    finally:
                        figures.setdefault(_name, {})["draw_s"] = time.perf_counter() - begin
                        figures[_name]["draw_imports_s"] = clock.take()

                setattr(module, name, wrapper)

    class _Figures:
        """Imports the plot modules on first use (as plot() does), then wraps them."""

        wrapped = False

    original_plot = cls.plot

    def plot(self, *a, **k):
        _Figures.before_plot_imports_s = clock.take()
        if not _Figures.wrapped:
            begin = time.perf_counter()
            from formation_dfd.plots import detection, formation

            _Figures.import_s = time.perf_counter() - begin
            _Figures.import_clock_s = clock.take()
            import matplotlib.figure

            savefig = matplotlib.figure.Figure.savefig

            def timed_savefig(fig, fname, *sa, **sk):
                begin = time.perf_counter()
                try:
                    return savefig(fig, fname, *sa, **sk)
                finally:
                    entry = figures.setdefault(Path(fname).stem, {})
                    entry["save_s"] = time.perf_counter() - begin
                    entry["save_imports_s"] = clock.take()

            matplotlib.figure.Figure.savefig = timed_savefig
            wrap_plot_module(formation)
            wrap_plot_module(detection)
            _Figures.wrapped = True
        return original_plot(self, *a, **k)

    cls.plot = plot
    clock.take()
    start = time.perf_counter()
    result.save(out)
    total = time.perf_counter() - start
    clock.take()
    save_imports = getattr(_Figures, "before_plot_imports_s", 0.0)
    figures_s = marks.get("plot", 0.0)
    record_summary = marks.get("summary", 0.0)
    steps["summary (summary.json)"] = {"s": record_summary, "imports_s": 0.0}
    steps["json files and traces.nc"] = {
        "s": total - figures_s - record_summary,
        "imports_s": save_imports,
    }
    steps["figures: plot modules and Matplotlib"] = {
        "s": getattr(_Figures, "import_s", 0.0),
        "imports_s": getattr(_Figures, "import_clock_s", 0.0),
    }
    steps["figures (all, in plot())"] = {"s": figures_s, "imports_s": 0.0}
    steps["save() total"] = {"s": total, "imports_s": 0.0}
    return {"steps": steps, "figures": figures}


def breakdown(fault: bool, repeats: int) -> dict[str, Any]:
    """Best of ``repeats`` fresh processes, step by step."""
    env = _env()
    runs = []
    with tempfile.TemporaryDirectory(prefix="run-out-steps-") as tmp:
        for k in range(repeats):
            out = Path(tmp) / f"out{k}"
            argv = [sys.executable, __file__, "--child", "fault" if fault else "no-fault"]
            proc = subprocess.run(
                [*argv, str(out)], env=env, capture_output=True, text=True, check=True
            )
            runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    start = min(_measure([sys.executable, "-c", "pass"], Path.cwd(), env) for _ in range(3))
    steps = {"python start (python -c pass)": {"s": start, "imports_s": 0.0}}
    for name in runs[0]["steps"]:
        best = min(runs, key=lambda r: r["steps"][name]["s"])["steps"][name]
        steps[name] = best
    figures = {}
    for name in runs[0]["figures"]:
        figures[name] = {
            key: min(r["figures"][name].get(key, 0.0) for r in runs)
            for key in ("draw_s", "draw_imports_s", "save_s", "save_imports_s")
        }
    return {"steps": steps, "figures": figures}


# ---------------------------------------------------------------------------- report
def report(variant: str, timing: dict[str, Any], parts: dict[str, Any]) -> str:
    lines = [f"run paper{' --no-fault' if variant == 'no-fault' else ''}"]
    lines.append(f"  whole command (fresh processes)  {'best':>7s} {'median':>7s}")
    for name, t in timing.items():
        lines.append(f"    {name:30s} {t['best_s']:6.2f}s {t['median_s']:6.2f}s")
    ratio = timing["--out"]["best_s"] / timing["no --out"]["best_s"]
    bare = timing["--out --no-figures"]["best_s"] / timing["no --out"]["best_s"]
    lines.append(f"    --out / no --out: {ratio:.2f}x  (--no-figures: {bare:.2f}x)")
    lines.append("  steps of --out (best of fresh processes)   s   of which imports")
    for name, t in parts["steps"].items():
        extra = f"   loop {t['loop_s']:.3f} s" if "loop_s" in t else ""
        lines.append(f"    {name:38s} {t['s']:6.2f}   {t['imports_s']:5.2f}{extra}")
    lines.append(f"  figures{'':27s} draw    save   (imports in them)")
    total = 0.0
    for name, t in parts["figures"].items():
        total += t["draw_s"] + t["save_s"]
        imports = t["draw_imports_s"] + t["save_imports_s"]
        lines.append(f"    {name:30s} {t['draw_s']:6.2f}  {t['save_s']:6.2f}   ({imports:.2f})")
    lines.append(f"    {'sum of the figures':30s} {total:6.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, metavar="N", help="runs per process")
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write them as JSON")
    parser.add_argument("--no-fault-only", action="store_true", help="the fault-free run only")
    parser.add_argument(
        "--src", type=Path, metavar="DIR", help="time these sources (default: this checkout's src)"
    )
    parser.add_argument("--child", nargs=2, metavar=("VARIANT", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.child[0] == "fault", Path(args.child[1]))))
        return 0
    if args.src is not None:
        SRC[0] = args.src.resolve()
    repeats = max(1, args.repeats)
    figures: dict[str, Any] = {"python": sys.version.split()[0], "repeats": repeats}
    print(f"sources: {SRC[0]}")
    variants = ["no-fault"] if args.no_fault_only else ["no-fault", "fault"]
    for variant in variants:
        timing = whole(variant == "fault", repeats)
        parts = breakdown(variant == "fault", repeats)
        figures[variant] = {"whole": timing, **parts}
        print(report(variant, timing, parts), flush=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"load average at the end: {load} ({os.cpu_count()} cores)")
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
