"""Benchmark of ``formation-dfd run paper --out DIR``: what writing the results folder costs.

Run ``python benchmarks/run_out.py`` (``--repeats N``, default 3; ``--no-fault-only`` for the
fault-free run alone; ``--json PATH`` to write the figures). ``--rev REV`` also times the
sources of git revision REV (exported once, with ``git archive``, to a folder of the system's
temporary directory that later runs reuse, with its Numba cache), interleaved with this
checkout's, so that both see the same load: ``--rev ccb3c3a`` gives the before and after of
the figures work. It prints, for the paper run without its faults (``--no-fault``) and with them:

* the whole command as fresh processes (``python -m formation_dfd.cli run paper ...``, what the
  console script runs): without ``--out``, with ``--out DIR --no-figures`` and with ``--out DIR``,
  interleaved; best and median of the repeats, and the ratio of ``--out DIR`` to the run
  without it;
* the same command taken apart, in a fresh process per repeat, step by step as
  ``run_from_args`` and ``SimulationResult.save`` take them: the interpreter's start (to this
  script's first line), the imports the command needs before it flies, the flight (the
  figures' process, ``plots.figure_worker``, forked as it starts, in sources that have one;
  of which the compiled loop), the headline's summary, then ``save()``: ``summary.json``,
  ``scenario.json`` with ``traces.nc``, and the figures (with the plot modules' imports in
  sources that import them here; with a figures' process, the wait for it); last the
  interpreter's exit (module teardown). Each step is the best of the repeats; the time its
  imports took (first imports only, the outermost) is shown apart;
* each figure's own cost, drawn (its ``plot_*`` function) and saved, warm, one after another
  in that process once the command's steps are timed (not counted in them), with the plot
  modules' imports and the extra the first figures of a process pay: their sum is what one
  process drawing them all takes.

Times are wall-clock seconds on whatever else the machine runs: the load average is printed
with them. Every source's Numba cache is filled by one run before any clock starts. A
benchmark, not a test: nothing here asserts.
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

STARTED = time.time()  # this script's first line after the standard library's imports

HERE = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------------------- sources
def export_revision(rev: str) -> Path:
    """``src`` of git revision ``rev``, exported once to a reused temporary folder."""
    sha = subprocess.run(
        ["git", "-C", str(HERE), "rev-parse", "--verify", f"{rev}^{{commit}}"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    root = Path(tempfile.gettempdir()) / "formation-dfd-run-out" / sha[:12]
    if not (root / "src" / "formation_dfd").is_dir():
        root.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "-C", str(HERE), "archive", sha, "src"], capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(root)], input=archive, check=True)
    return root / "src"


def _env(src: Path) -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(src), os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path}


def _measure(argv: list[str], cwd: Path, env: dict[str, str]) -> float:
    """Wall time (s) of one fresh process, which must succeed."""
    start = time.perf_counter()
    subprocess.run(
        argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True
    )
    return time.perf_counter() - start


# ---------------------------------------------------------------------------- whole commands
def commands(fault: bool) -> dict[str, list[str]]:
    """Label -> argv of the whole commands timed for one scenario variant."""
    cli = [sys.executable, "-m", "formation_dfd.cli", "run", "paper"]
    if not fault:
        cli.append("--no-fault")
    return {
        "python -c pass": [sys.executable, "-c", "pass"],
        "no --out": cli,
        "--out DIR --no-figures": [*cli, "--out", "bare", "--no-figures"],
        "--out DIR": [*cli, "--out", "full"],
    }


def whole(fault: bool, repeats: int, sources: dict[str, Path]) -> dict[str, Any]:
    """Per source: best and median wall time of each command, all interleaved."""
    argvs = commands(fault)
    samples = {label: {name: [] for name in argvs} for label in sources}
    with tempfile.TemporaryDirectory(prefix="run-out-") as tmp:
        for src in sources.values():
            _measure(argvs["no --out"], Path(tmp), _env(src))  # fill the Numba cache
        for _ in range(repeats):
            for name, argv in argvs.items():
                for label, src in sources.items():
                    samples[label][name].append(_measure(argv, Path(tmp), _env(src)))
    return {
        label: {n: {"best_s": min(s), "median_s": statistics.median(s)} for n, s in runs.items()}
        for label, runs in samples.items()
    }


# ---------------------------------------------------------------------------- steps
class _ImportClock:
    """Seconds spent in imports that load new modules (the outermost import only)."""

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
        """The import time since the last call."""
        spent, self.spent = self.spent, 0.0
        return spent


def _child(fault: bool, out: Path) -> dict[str, Any]:
    """One cold ``run paper [--no-fault] --out OUT``, timed step by step (in this process, which
    must be fresh) as ``formation-dfd run`` takes them: where the command forks its figures'
    process before the flight (``plots.figure_worker``), so does this. ``save()`` is the
    command's own, its parts timed by wrapping what it calls. Then, in this process, each
    figure drawn and saved once more, warm, for its own cost."""
    clock = _ImportClock()
    clock.install()
    steps: dict[str, dict[str, float]] = {}

    def record(name: str, seconds: float, imports: float | None = None) -> None:
        steps[name] = {"s": seconds, "imports_s": clock.take() if imports is None else imports}

    start = time.perf_counter()
    import formation_dfd.cli
    from formation_dfd.simulation import engine

    try:
        from formation_dfd.cli.scenario_options import scenario_from_args
    except ImportError:  # sources from before the cli package (--rev of an older revision)
        from formation_dfd.simulation.run_cli import scenario_from_args

    parser = formation_dfd.cli.build_parser(("run",))  # as main() builds it for "run"
    argv = ["run", "paper", "--out", str(out)] + ([] if fault else ["--no-fault"])
    args = parser.parse_args(argv)
    scenario = scenario_from_args(args)
    record("imports for run, the scenario", time.perf_counter() - start)

    try:
        from formation_dfd.plots.figure_worker import FigureWorker
    except ImportError:  # sources from before it: the figures are drawn after the flight
        FigureWorker = None
    start = time.perf_counter()
    worker = FigureWorker() if FigureWorker is not None else None
    result = engine.simulate(scenario)
    record("flight (the figures' process forked first)", time.perf_counter() - start)
    steps["flight (the figures' process forked first)"]["loop_s"] = result.wall_time_s

    start = time.perf_counter()
    result.summary()
    record("summary (the headline)", time.perf_counter() - start)

    from formation_dfd.results.result import SimulationResult

    spent: dict[str, float] = {"summary": 0.0, "plot": 0.0}
    original_summary = SimulationResult.summary
    # The figures: drawn by save()'s draw callback (plots.run.plot_run, what save_run passes),
    # or, in sources from before the layers, by the SimulationResult.plot method it called.
    old_layout = hasattr(SimulationResult, "plot")
    if old_layout:
        original_plot = SimulationResult.plot
    else:
        from formation_dfd.plots.run import plot_run as original_plot

    def summary(self):
        begin = time.perf_counter()
        try:
            return original_summary(self)
        finally:
            spent["summary"] += time.perf_counter() - begin

    def plot(self, *a, **k):
        spent["before_plot_imports"] = clock.take()
        begin = time.perf_counter()
        try:
            if worker is not None:
                return original_plot(self, *a, worker=worker, **k)
            return original_plot(self, *a, **k)
        finally:
            spent["plot"] = time.perf_counter() - begin
            spent["plot_imports"] = clock.take()

    SimulationResult.summary = summary
    clock.take()
    start = time.perf_counter()
    if old_layout:
        SimulationResult.plot = plot
        result.save(out)
    else:
        result.save(out, draw=plot)
    total = time.perf_counter() - start
    clock.take()
    steps["_clock"] = {"started": STARTED, "ended": time.time()}
    rest = total - spent["summary"] - spent["plot"]
    record("save(): summary.json", spent["summary"], 0.0)
    record("save(): scenario.json, traces.nc", rest, spent.get("before_plot_imports", 0.0))
    record("save(): the figures (imports included)", spent["plot"], spent.get("plot_imports"))
    record("save() in all", total, 0.0)
    if worker is not None:
        worker.close()
    begin = time.perf_counter()
    figures = _figure_costs(result, out.with_name(out.name + "-alone"))
    steps["_clock"]["extra_s"] = time.perf_counter() - begin  # not the command's: left out
    steps["_clock"]["ended"] = time.time()
    return {"steps": steps, "figures": figures}


def _figure_costs(result: Any, out: Path) -> dict[str, dict[str, float]]:
    """Each figure of ``result`` drawn (its ``plot_*`` function) and saved, one after another in
    this process, after its plot modules are imported and one figure drawn (what a process pays
    once, timed as ``(first figure's extra)``)."""
    from formation_dfd.plots import two_processes

    try:
        from formation_dfd.plots.run import figure_jobs
    except ImportError:  # sources from before figure_jobs: the jobs plot_run hands on
        from formation_dfd.plots import run

        def figure_jobs(result):
            caught = []
            saved, run_save = two_processes.save_figures, getattr(run, "save_figures", None)
            two_processes.save_figures = lambda jobs, *a, **k: caught.extend(jobs)
            try:
                run.plot_run(result, out)
            finally:
                two_processes.save_figures = saved
                if run_save is not None:
                    run.save_figures = run_save
            return caught

    from formation_dfd.plots.canvas import save_png

    out.mkdir(parents=True, exist_ok=True)
    jobs = figure_jobs(result)
    costs: dict[str, dict[str, float]] = {}
    begin = time.perf_counter()
    import matplotlib.pyplot as plt

    from formation_dfd.plots import detection, formation  # noqa: F401

    imports = time.perf_counter() - begin
    for round_ in ("first", "warm"):
        for name, draw, _ in jobs:
            begin = time.perf_counter()
            fig = draw()
            drawn = time.perf_counter()
            save_png(fig, out / f"{name}.png", dpi=110)
            saved = time.perf_counter()
            plt.close(fig)
            if round_ == "warm":
                costs[name] = {"draw_s": drawn - begin, "save_s": saved - drawn}
            else:
                costs.setdefault("_first", {"draw_s": 0.0, "save_s": 0.0})
                costs["_first"]["draw_s"] += drawn - begin
                costs["_first"]["save_s"] += saved - drawn
    first = costs.pop("_first")
    warm = sum(c["draw_s"] + c["save_s"] for c in costs.values())
    costs["(plot modules, Matplotlib: imports)"] = {"draw_s": imports, "save_s": 0.0}
    costs["(first figures' extra, once a process)"] = {
        "draw_s": first["draw_s"] + first["save_s"] - warm,
        "save_s": 0.0,
    }
    return costs


def breakdown(fault: bool, repeats: int, sources: dict[str, Path]) -> dict[str, Any]:
    """Per source: each step's best over ``repeats`` fresh processes (sources interleaved)."""
    runs: dict[str, list[dict[str, Any]]] = {label: [] for label in sources}
    with tempfile.TemporaryDirectory(prefix="run-out-steps-") as tmp:
        for k in range(repeats):
            for j, (label, src) in enumerate(sources.items()):
                argv = [sys.executable, __file__, "--child", "fault" if fault else "no-fault"]
                launched = time.time()
                proc = subprocess.run(
                    [*argv, str(Path(tmp) / f"out-{j}-{k}")],
                    env=_env(src),
                    capture_output=True,
                    text=True,
                    check=True,
                )
                done = time.time()
                run = json.loads(proc.stdout.strip().splitlines()[-1])
                clock = run["steps"].pop("_clock")
                run["steps"] = {
                    "interpreter start (to the first line)": {
                        "s": clock["started"] - launched,
                        "imports_s": 0.0,
                    },
                    **run["steps"],
                    "interpreter exit (after save())": {
                        "s": done - clock["ended"],
                        "imports_s": 0.0,
                    },
                    "the process in all": {
                        "s": done - launched - clock["extra_s"],
                        "imports_s": 0.0,
                    },
                }
                runs[label].append(run)
    out = {}
    for label in sources:
        steps = {}
        first = runs[label][0]
        for name in first["steps"]:
            steps[name] = min(runs[label], key=lambda r, n=name: r["steps"][n]["s"])["steps"][name]
        figures = {
            name: {
                key: min(r["figures"][name].get(key, 0.0) for r in runs[label])
                for key in ("draw_s", "draw_imports_s", "save_s", "save_imports_s")
            }
            for name in first["figures"]
        }
        out[label] = {"steps": steps, "figures": figures}
    return out


# ---------------------------------------------------------------------------- report
def report(variant: str, timing: dict[str, Any], parts: dict[str, Any], repeats: int) -> str:
    labels = list(timing)
    width = 10
    head = "".join(f"{label[:width]:>{2 * width + 2}s}" for label in labels)
    lines = [f"run paper{' --no-fault' if variant == 'no-fault' else ''}", f"{'':42s}{head}"]
    lines.append(
        f"  whole command, {repeats} fresh processes{'':5s}"
        + "".join(f"{'best':>{width}s}  {'median':>{width}s}" for _ in labels)
    )
    for name in timing[labels[0]]:
        cells = "".join(
            f"{timing[lb][name]['best_s']:{width}.2f}  {timing[lb][name]['median_s']:{width}.2f}"
            for lb in labels
        )
        lines.append(f"    {name:38s}{cells}")
    for name in ("--out DIR", "--out DIR --no-figures"):
        cells = "".join(
            f"{timing[lb][name]['best_s'] / timing[lb]['no --out']['best_s']:{width}.2f}x"
            + " " * (width + 1)
            for lb in labels
        )
        lines.append(f"    {name + ' / no --out':38s}{cells}")
    lines.append(
        f"  steps of --out DIR, best of {repeats}{'':10s}"
        + "".join(f"{'s':>{width}s}  {'imports':>{width}s}" for _ in labels)
    )
    for name in parts[labels[0]]["steps"]:
        cells = ""
        for lb in labels:
            t = parts[lb]["steps"].get(name, {"s": float("nan"), "imports_s": float("nan")})
            cells += f"{t['s']:{width}.2f}  {t['imports_s']:{width}.2f}"
        lines.append(f"    {name:38s}{cells}")
        if name.startswith("flight"):
            cells = "".join(
                f"{parts[lb]['steps'][name]['loop_s']:{width}.2f}" + " " * (width + 2)
                for lb in labels
            )
            lines.append(f"      {'of which the compiled loop':36s}{cells}")
    cells = "".join(f"{'draw':>{width}s}  {'save':>{width}s}" for _ in labels)
    lines.append(f"  each figure, in one process, warm{'':9s}{cells}")
    names = list(dict.fromkeys(n for lb in labels for n in parts[lb]["figures"]))
    for name in names:
        cells = ""
        for lb in labels:
            t = parts[lb]["figures"].get(name)
            cells += (
                f"{t['draw_s']:{width}.2f}  {t['save_s']:{width}.2f}"
                if t
                else f"{'-':>{width}s}  {'-':>{width}s}"
            )
        lines.append(f"      {name:36s}{cells}")
    cells = "".join(
        f"{sum(t['draw_s'] + t['save_s'] for t in parts[lb]['figures'].values()):{width}.2f}"
        + " " * (width + 2)
        for lb in labels
    )
    lines.append(f"      {'sum (one process would take)':36s}{cells}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, metavar="N", help="runs per process")
    parser.add_argument("--rev", metavar="REV", help="also time git revision REV's sources")
    parser.add_argument("--no-fault-only", action="store_true", help="the fault-free run only")
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write them as JSON")
    parser.add_argument("--child", nargs=2, metavar=("VARIANT", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.child[0] == "fault", Path(args.child[1]))))
        return 0
    sources = {}
    if args.rev:
        sources[args.rev] = export_revision(args.rev)
    sources["this checkout"] = HERE / "src"
    repeats = max(1, args.repeats)
    figures: dict[str, Any] = {
        "python": sys.version.split()[0],
        "repeats": repeats,
        "sources": {label: str(src) for label, src in sources.items()},
    }
    for label, src in sources.items():
        print(f"{label}: {src}")
    print(f"load average at the start: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    variants = ["no-fault"] if args.no_fault_only else ["no-fault", "fault"]
    for variant in variants:
        timing = whole(variant == "fault", repeats, sources)
        parts = breakdown(variant == "fault", repeats, sources)
        figures[variant] = {"whole": timing, "steps": parts}
        print(report(variant, timing, parts, repeats), flush=True)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"load average at the end: {load} ({os.cpu_count()} cores)")
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
