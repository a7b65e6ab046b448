"""Our own runs as telemetry: a run folder's ``traces.nc`` read as the tidy table's samples.

A run written by ``formation-dfd run --out DIR`` (:mod:`formation_dfd.results.traces_file`)
records, every ``record_interval``, each vehicle's true state, its onboard navigation estimate,
its held sensor outputs and the range and body-frame bearing it measures to the first vehicle
it senses. :func:`read_traces` turns them into the rows a flight log would hold:

* ``gps`` rows, one per vehicle and recorded sample, from ``positions``:

  - ``"detector"`` (default): the own position the loop's detectors read
    (``traces.detector_position``: the navigation estimate with each GPS correction released
    over ``detection.gps_release``, docs/detection.md D10; z from the estimate), so that the
    detectors fed the log read what they read in flight; a run written before that variable
    existed gives its estimate instead;
  - ``"estimate"``: the onboard navigation estimate (``traces.estimate``), the position the
    vehicle's own guidance uses, and what an autopilot logs as its position (PX4's
    ``vehicle_local_position`` is its estimator's output, not the raw fixes);
  - ``"gps"``: the GPS fixes alone (``measured`` gps_x, gps_y), one row each time the held
    fix changes (every GPS period, 1 s in the paper's Table 1), z from the sonar;
  - ``"true"``: the simulated truth (``traces.state``), a check rather than a log.

* ``relative`` rows (``relative=True``, default), one per recorded sample, of the vehicle's
  measurement of the first vehicle it senses (``links`` slot 0): the measured range along the
  measured bearing turned to the world by the vehicle's own yaw estimate, as the loop turns it
  (``simulation/kernel.py``), target minus self, m. They are the raw measurements, not the
  loop's filtered relative estimate (which a run does not record): with noisy sensors the
  detectors fed this log see more noise than the loop's, with ideal sensors the same inputs.

Frames: x and y are the simulator's planar axes as they are; z is turned from the simulator's
positive-down to up. Samples are held values: a log recorded every step (``record_interval =
dt``) gives the detectors the loop's own inputs; a coarser one, the same signals held longer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from formation_dfd.telemetry.table import Telemetry, TelemetryError, telemetry_from_arrays

__all__ = ["POSITION_SOURCES", "TRACES_NAME", "is_traces", "read_traces"]

TRACES_NAME = "traces.nc"
POSITION_SOURCES = ("detector", "estimate", "gps", "true")


def is_traces(path: str | Path) -> bool:
    """Whether ``path`` names a run's traces: a ``.nc`` file, or a folder holding traces.nc."""
    p = Path(path)
    return p.suffix.lower() == ".nc" or (p.is_dir() and (p / TRACES_NAME).is_file())


def read_traces(
    path: str | Path,
    *,
    positions: str = "detector",
    relative: bool = True,
    vehicles: list[int] | None = None,
) -> Telemetry:
    """A run's ``traces.nc`` (or the run folder holding it) as checked telemetry.

    Parameters
    ----------
    path : path
        ``traces.nc``, or a folder written by ``formation-dfd run --out``.
    positions : {"detector", "estimate", "gps", "true"}
        The source of the ``gps`` rows (see the module's docstring; default the own position
        the detectors read).
    relative : bool
        Add the ``relative`` rows of each vehicle's measurement of the first vehicle it senses.
    vehicles : list of int, optional
        Ids that must appear (the formation's).

    Returns
    -------
    Telemetry
        ``gps`` rows (s, m, east-north-up) and, with ``relative``, the ``relative`` rows
        (target minus self, m).

    Raises
    ------
    TelemetryError
        Not a readable traces file, a bad ``positions``, or samples that cannot be a log.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> scenario = fd.load_scenario("paper").override(n_vehicles=2, duration=2.0, faults=[])
    >>> folder = fd.save_run(fd.simulate(scenario, seed=1), "run", figures=False)
    >>> log = fd.read_traces(folder)
    >>> log.vehicles, float(log.t.max())
    ([1, 2], 2.0)
    """
    import netCDF4

    if positions not in POSITION_SOURCES:
        raise TelemetryError(
            f"positions = {positions!r}; give one of {', '.join(POSITION_SOURCES)}"
        )
    p = Path(path)
    if p.is_dir():
        p = p / TRACES_NAME
    if not p.is_file():
        raise TelemetryError(f"{p}: no such file (give a run's traces.nc or its folder)")
    try:
        with netCDF4.Dataset(str(p), mode="r") as nc:
            nc.set_auto_mask(False)
            t = np.asarray(nc["time"][:], dtype=np.float64)
            ids = np.asarray(nc["vehicle"][:], dtype=np.int64)
            source = {"estimate": "estimate", "true": "state", "gps": "measured"}.get(positions)
            if positions == "detector":
                pos = np.asarray(nc["estimate"][:, :, :3], dtype=np.float64)
                if "detector_position" in nc.variables:
                    pos[:, :, :2] = np.asarray(nc["detector_position"][:], dtype=np.float64)
            else:
                pos = np.asarray(nc[source][:], dtype=np.float64)
            yaw = np.asarray(nc["estimate"][:, :, 3], dtype=np.float64)
            rng = np.asarray(nc["relative_range"][:], dtype=np.float64)
            bearing = np.asarray(nc["relative_bearing"][:], dtype=np.float64)
            links = np.asarray(nc["links"][:, :, 0], dtype=np.int64)
    except (OSError, IndexError, KeyError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise TelemetryError(f"{p}: not a run's traces file ({reason})") from None
    n_t, n_v = t.size, ids.size
    time_grid = np.repeat(t, n_v)
    vehicle = np.tile(ids, n_t)
    xyz = np.stack((pos[:, :, 0], pos[:, :, 1], -pos[:, :, 2]), axis=-1).reshape(-1, 3)
    keep = np.all(np.isfinite(xyz[:, :2]), axis=1)
    if positions == "gps":  # a row per fix: where the held value changes
        held = pos[:, :, :2]
        fresh = np.ones((n_t, n_v), dtype=bool)
        fresh[1:] = np.any(held[1:] != held[:-1], axis=2)
        keep &= fresh.ravel()
    rows = [(time_grid[keep], vehicle[keep], 0, np.full(keep.sum(), -1), xyz[keep])]
    if relative:
        angle = bearing + yaw
        d = np.stack((rng * np.cos(angle), rng * np.sin(angle), np.zeros_like(rng)), axis=-1)
        d = d.reshape(-1, 3)
        target = links.ravel()
        live = (target > 0) & np.all(np.isfinite(d), axis=1)
        d[:, 2] = np.nan  # planar: no dz
        rows.append((time_grid[live], vehicle[live], 1, ids[target[live] - 1], d[live]))
    t_all = np.concatenate([r[0] for r in rows])
    v_all = np.concatenate([r[1] for r in rows])
    k_all = np.concatenate([np.full(r[0].size, r[2], dtype=np.int64) for r in rows])
    j_all = np.concatenate([np.asarray(r[3], dtype=np.int64) for r in rows])
    x_all = np.concatenate([r[4] for r in rows])
    order = np.lexsort((k_all, v_all, t_all))  # by time, then vehicle, gps before relative
    return telemetry_from_arrays(
        str(p),
        t_all[order],
        v_all[order],
        k_all[order],
        j_all[order],
        x_all[order],
        vehicles=vehicles,
    )
