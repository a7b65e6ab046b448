"""Run a campaign on Dask distributed, recording each finished batch in the store at once.

:func:`run_campaign`:

1. opens (or creates) ``DIR/campaign.sqlite`` for the spec (a DIR of another spec is refused);
2. expands the spec (:func:`~formation_dfd.campaigns.spec.runs`) and drops the run_keys already
   recorded: a campaign started again resumes where it stopped;
3. if the compiled loop is not in Numba's cache yet, runs the first pending run here (it
   compiles once, 15-40 s) so that the workers load it rather than compile it side by side;
4. starts a :class:`distributed.LocalCluster` (processes, one thread each, no dashboard) or
   connects to the scheduler at ``scheduler``; submits the runs in batches of ``batch``
   (:func:`~formation_dfd.campaigns.worker.run_batch`) and records each batch's rows in
   SQLite in this process as they arrive (``as_completed``);
5. exports ``DIR/runs.parquet`` and ``DIR/run_faults.parquet`` at the end.

A worker killed mid-batch: the scheduler gives its batch to another worker (Dask's own
rescheduling); its rows are recorded once (``INSERT OR IGNORE`` on run_key). A batch that
killed ``distributed.scheduler.allowed-failures`` + 1 workers is given up (its runs are not
recorded, so the next start retries them) and the campaign ends with exit status 1.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from formation_dfd.errors import FormationDFDError
from formation_dfd.interrupts import deferred

__all__ = ["DEFAULT_BATCH", "CampaignOutcome", "batches", "run_campaign"]

DEFAULT_BATCH = 8
"""Runs per Dask task. A paper run takes about 0.1 s of a worker, a task some ms of the
scheduler's and the network's: 8 runs make that overhead < 1 % and still leave hundreds of
tasks to share among the workers of a 2,500-run campaign."""

ProgressFn = Callable[[int, int, int, float], None]  # (done, failed, total, elapsed s)


class SchedulerError(FormationDFDError):
    """The scheduler could not be reached (exit status 2: a bad --scheduler)."""


@dataclass(frozen=True)
class CampaignOutcome:
    """What a call of :func:`run_campaign` did."""

    total: int  # runs of the campaign
    skipped: int  # already recorded when it started
    recorded: int  # recorded by this call
    failed: int  # of those, status failed or nan_value
    lost: int  # runs of batches given up (killed workers): not recorded, retried next time
    wall_s: float
    workers: int  # Dask workers that ran them (0: none needed)
    parquet: tuple[Path, Path] | None  # runs.parquet and run_faults.parquet, if exported


def default_workers() -> int:
    """Processes a campaign or a calibration uses by default: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def batches(items: list[Any], size: int) -> list[list[Any]]:
    """``items`` cut into lists of at most ``size``, in order."""
    return [items[i : i + size] for i in range(0, len(items), size)]


DASK_LOGGERS = ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker")
# What logs an exception raised in a callback of Dask's event loop (tornado's, asyncio's).
LOOP_LOGGERS = ("tornado.application", "asyncio")


@contextlib.contextmanager
def _loggers_at(level: int, names: tuple[str, ...]) -> Iterator[None]:
    """The loggers ``names`` at ``level`` inside the block, as they were after it."""
    saved = {n: logging.getLogger(n).level for n in names}
    for n in names:
        logging.getLogger(n).setLevel(level)
    try:
        yield
    finally:
        for n, lvl in saved.items():
            logging.getLogger(n).setLevel(lvl)


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's own chatter, handled on purpose: its loggers at ERROR (a worker that restarts
    after a kill logs warnings that are expected here), and the warnings it raises about ports
    in use or the dashboard ignored (we ask for a random port and no dashboard; a warning that
    the requested port was taken is then about nobody's choice)."""
    with _loggers_at(logging.ERROR, DASK_LOGGERS), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*[Pp]ort .* is already in use.*")
        warnings.filterwarnings("ignore", message=r".*dashboard.*")
        warnings.filterwarnings("ignore", message=r".*[Cc]reating scratch directories.*")
        yield


def _local_cluster(workers: int, box: list):
    """A LocalCluster of ``workers`` processes, one thread each, dashboard off.

    Started with SIGINT blocked: the worker processes inherit the mask, so that a Ctrl-C at the
    terminal (sent to the whole process group) stops only this process, which then closes the
    cluster, rather than printing a traceback from each worker. The cluster is put in ``box``
    before the mask is lifted: a SIGINT held meanwhile is raised then, and the caller's clean-up
    still finds the cluster to close.
    """
    from distributed import LocalCluster

    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        box.append(
            LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                scheduler_port=0,
                # The worker processes log nothing below CRITICAL: their ERROR records are a
                # task's exception (the client receives it; the run is recorded as failed) or
                # their scheduler gone during a stop ("Failed to communicate with scheduler
                # during heartbeat", with a traceback), neither a line for the terminal.
                silence_logs=logging.CRITICAL,
                host="127.0.0.1",
            )
        )
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def run_campaign(
    spec,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    batch: int | None = None,
    progress: ProgressFn | None = None,
    export: bool = True,
) -> CampaignOutcome:
    """Run (or resume) a campaign into ``out``; see the module docstring.

    Parameters
    ----------
    spec : CampaignSpec
        The validated campaign (:func:`~formation_dfd.campaigns.spec.load_campaign`).
    out : path
        DIR of the store.
    workers : int, optional
        Processes of the local cluster (default: the cores this process may use). Ignored with
        ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``): its workers run the runs.
    batch : int, optional
        Runs per task (default :func:`default_batch`: :data:`DEFAULT_BATCH`, fewer for a short
        campaign).
    progress : callable, optional
        ``progress(done, failed, total, elapsed_s)`` after each batch recorded (and once at
        the start, with the runs already recorded).
    export : bool
        Write ``DIR/runs.parquet`` and ``DIR/run_faults.parquet`` at the end.

    Returns
    -------
    CampaignOutcome
        Runs recorded, skipped (already in the store), failed and lost; the wall time (s).

    Raises
    ------
    FormationDFDError
        A bad option (``batch`` or ``workers`` below 1), named as the command's option.
    StoreError
        ``out`` is not a folder, is not a campaign store, or holds another campaign.
    CommandFailed
        ``out`` cannot be created or written.
    SchedulerError
        The Dask scheduler given cannot be reached.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> spec = fd.load_campaign("smoke")
    >>> outcome = fd.run_campaign(spec, "campaign", workers=2)  # doctest: +SKIP
    >>> fd.run_campaign(spec, "campaign", workers=0)
    Traceback (most recent call last):
    ...
    formation_dfd.errors.FormationDFDError: --workers: 0; give at least 1
    """
    from formation_dfd.campaigns.spec import canonical_json, run_key, runs, spec_document
    from formation_dfd.campaigns.store import CampaignStore

    if batch is not None and batch < 1:
        raise FormationDFDError(f"--batch: {batch}; give at least 1")
    if workers is not None and workers < 1:
        raise FormationDFDError(f"--workers: {workers}; give at least 1")
    start = time.perf_counter()
    every = runs(spec)
    store = CampaignStore.create_or_open(out, canonical_json(spec_document(spec)))
    try:
        done_keys = store.finished_keys()
        pending = [p for p in every if run_key(p) not in done_keys]
        skipped = len(every) - len(pending)
        counts = store.counts()
        failed_before = sum(v for k, v in counts.items() if k != "complete")
        state = {"recorded": 0, "failed": 0, "lost": 0}

        def record(rows: list[dict[str, Any]]) -> None:
            store.record(rows)
            state["recorded"] += len(rows)
            state["failed"] += sum(r["status"] != "complete" for r in rows)
            if progress is not None:
                progress(
                    skipped + state["recorded"],
                    failed_before + state["failed"],
                    len(every),
                    time.perf_counter() - start,
                )

        if progress is not None:
            progress(skipped, failed_before, len(every), 0.0)
        n_workers = 0
        if pending and scheduler is None:
            pending = _warm_here(pending, record)
        if pending:
            n = min(default_workers() if workers is None else workers, len(pending))
            n_workers = _run_on_dask(
                pending,
                record,
                state,
                workers=n,
                scheduler=scheduler,
                batch=default_batch(len(pending), n) if batch is None else batch,
            )
        parquet = store.export_parquet() if export else None
    finally:
        store.close()
    return CampaignOutcome(
        total=len(every),
        skipped=skipped,
        recorded=state["recorded"],
        failed=state["failed"],
        lost=state["lost"],
        wall_s=time.perf_counter() - start,
        workers=n_workers,
        parquet=parquet,
    )


def _warm_here(pending: list[dict], record: Callable[[list[dict]], None]) -> list[dict]:
    """Run the first pending run in this process if the loop is not compiled yet (it compiles
    it into Numba's cache, which the local workers then load); the runs left."""
    from formation_dfd.compiled import cache_is_warm, compile_notice
    from formation_dfd.simulation import kernel

    if cache_is_warm(kernel.simulate_kernel):
        return pending
    from formation_dfd.campaigns.worker import run_batch

    with compile_notice(kernel.simulate_kernel):
        record(run_batch(pending[:1]))
    return pending[1:]


def _run_on_dask(
    pending: list[dict],
    record: Callable[[list[dict]], None],
    state: dict[str, int],
    *,
    workers: int,
    scheduler: str | None,
    batch: int,
) -> int:
    """Submit the pending runs in batches and record each as it completes; the worker count."""
    from distributed import as_completed
    from distributed.client import FutureCancelledError
    from distributed.scheduler import KilledWorker

    from formation_dfd.campaigns.spec import run_key
    from formation_dfd.campaigns.worker import run_batch

    with _dask(workers, scheduler) as client:
        n_workers = len(client.scheduler_info(n_workers=-1)["workers"])
        futures = [
            client.submit(run_batch, b, key=f"run_batch-{run_key(b[0])}-{len(b)}", pure=False)
            for b in batches(pending, batch)
        ]
        sizes = {f.key: len(b) for f, b in zip(futures, batches(pending, batch), strict=True)}
        for future in as_completed(futures):
            try:
                rows = future.result()
            except (KilledWorker, FutureCancelledError) as exc:
                state["lost"] += sizes[future.key]
                print(
                    f"formation-dfd campaign: a batch of {sizes[future.key]} runs was given "
                    f"up ({type(exc).__name__}); they are retried at the next start",
                    file=sys.stderr,
                )
                continue
            record(rows)
            future.release()
        return n_workers


@contextlib.contextmanager
def _dask(workers: int, scheduler: str | None) -> Iterator[Any]:
    """A Dask client, Dask's chatter handled (:func:`_quiet_dask`), closed whole at the end
    with the local cluster it started, if any (a second signal waits for that)."""
    box: list = []  # the local cluster, once started
    client = None
    with _quiet_dask():
        try:
            client = _client(workers, scheduler, box)
            yield client
        finally:
            # The shutdown, whole: a second signal waits for it (interrupts.py). Closing with
            # tasks in flight (after Ctrl-C), Dask's loop can fail in its own callbacks
            # (distributed.utils' cancel raising NameError, "Couldn't gather keys"): logged
            # by tornado and the scheduler as tracebacks that are about nothing of ours.
            with deferred(), _loggers_at(logging.CRITICAL, DASK_LOGGERS + LOOP_LOGGERS):
                if client is not None:
                    client.close(timeout=10)
                for cluster in box:
                    cluster.close(timeout=10)


def _client(workers: int, scheduler: str | None, box: list):
    """A Dask client of a new local cluster (put in ``box``) or of the scheduler given."""
    from distributed import Client

    if scheduler is None:
        _local_cluster(workers, box)
        return Client(box[0])
    try:
        client = Client(scheduler, timeout=20)
    except (OSError, TimeoutError) as exc:
        raise SchedulerError(
            f"--scheduler: cannot reach a Dask scheduler at {scheduler!r} "
            f"({type(exc).__name__}: {exc}); start one with 'dask scheduler' and "
            "give the address it prints"
        ) from None
    client.wait_for_workers(1, timeout=60)
    return client


def map_on_dask(
    func: Callable[..., Any],
    args_list: list[tuple],
    *,
    workers: int,
    scheduler: str | None = None,
    done: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """``[func(*args) for args in args_list]`` on Dask, in order: a local cluster of ``workers``
    processes (one thread each) or the scheduler at ``scheduler``; ``done(i, result)`` as each
    arrives. What the campaign runner uses for its batches, for any pure function (the
    thresholds calibration's seeds, issue 7)."""
    from distributed import as_completed

    with _dask(workers, scheduler) as client:
        futures = [client.submit(func, *args, pure=False) for args in args_list]
        where = {f.key: i for i, f in enumerate(futures)}
        out: list[Any] = [None] * len(futures)
        for future in as_completed(futures):
            i = where[future.key]
            out[i] = future.result()
            future.release()
            if done is not None:
                done(i, out[i])
        return out


def default_batch(n_runs: int, workers: int) -> int:
    """A batch size for ``n_runs`` on ``workers``: :data:`DEFAULT_BATCH`, smaller when that
    would leave fewer than 4 tasks per worker (a short campaign still uses them all)."""
    return max(1, min(DEFAULT_BATCH, math.ceil(n_runs / (4 * max(1, workers)))))
