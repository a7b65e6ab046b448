"""``traces.nc`` written with netCDF4 directly: the file xarray's netcdf4 engine writes, faster.

``SimulationResult.dataset.to_netcdf(path, engine="netcdf4")`` spends most of its time on
imports, not on the file: xarray itself and pandas, then dask (installed for the campaigns),
which xarray imports to ask whether the data are dask arrays and which dask scheduler runs, and
dask's distributed package with it. For the paper run's 11 MB (``benchmarks/run_out.py``, a
loaded 2-core machine): 0.1 s of writing, 1.3-1.6 s of imports, and about 0.8 s more when the
interpreter exits and tears those modules down. :func:`write_traces` writes the same file with
netCDF4 alone: the same dimensions in the same order, the same variables (order, type,
dimensions, contiguous storage, no compression, native byte order), the same attributes (order
and types, the NaN ``_FillValue`` xarray gives floating-point variables, the ``coordinates``
attribute naming ``state_units`` and ``sensor_units``) and the data bit for bit: the same
bytes (``tests/results/test_traces_file.py``). Compression would not pay: zlib (level 1 to 4,
with or without shuffle) takes 0.6 s more for a file 20 % smaller.

:data:`LAYOUT` must follow ``SimulationResult._build_dataset``, which builds the Dataset
(that test fails if one changes without the other).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from formation_dfd.results.result import SimulationResult

__all__ = ["LAYOUT", "RMS_DESCRIPTION", "write_traces"]

# What the ``residue_rms`` variable holds: the evaluation the alarm tests (detection.evaluation).
RMS_DESCRIPTION = (
    "evaluation of the residue: its rms over the window (evaluation rms), "
    "or the GLR's G in both axes (evaluation glr)"
)

_TV = ("time", "vehicle")
# Data variables, in the Dataset's order: name, dimensions, units, long_name, and the
# non-dimension coordinate xarray names in their ``coordinates`` attribute (or None).
LAYOUT: tuple[tuple[str, tuple[str, ...], str, str, str | None], ...] = (
    ("state", (*_TV, "state_channel"), "see state_units", "true state", "state_units"),
    ("estimate", (*_TV, "state_channel"), "see state_units", "onboard estimate", "state_units"),
    (
        "detector_position",
        (*_TV, "axis_xy"),
        "m",
        "own position the detectors read (GPS corrections released)",
        None,
    ),
    (
        "consistency",
        (*_TV, "consistency_sensor"),
        "1",
        "own-consistency: mean normalised innovation squared",
        None,
    ),
    (
        "measured",
        (*_TV, "sensor_channel"),
        "see sensor_units",
        "held sensor output",
        "sensor_units",
    ),
    ("relative_range", _TV, "m", "measured range to first sensed vehicle", None),
    ("relative_bearing", _TV, "rad", "measured body-frame bearing to it", None),
    ("motor_force", (*_TV, "motor"), "N", "motor force produced", None),
    ("attitude_command", (*_TV, "axis_pr"), "rad", "pitch and roll commands (A3/A4)", None),
    ("target", (*_TV, "axis_xy"), "m", "where the law puts the vehicle", None),
    ("spacing_error", _TV, "m", "distance to where the law puts the vehicle", None),
    ("heading", _TV, "rad", "course psi_i used in the offsets", None),
    ("links", (*_TV, "link"), "1", "followed vehicle ids (0: none)", None),
    ("role", _TV, "1", "0 leader, 1 follower, 2 hovering (safe action)", None),
    ("residue", (*_TV, "slot", "axis_xy"), "m", "residue r of Eq. (13) per slot", None),
    ("residue_rms", (*_TV, "slot", "axis_xy"), "m", RMS_DESCRIPTION, None),
    ("threshold", (*_TV, "slot"), "m", "J_th of the slot", None),
    ("watched", (*_TV, "slot"), "1", "vehicle the slot watches (0: none)", None),
    ("alarm", (*_TV, "slot"), "1", "the slot has alarmed", None),
    (
        "plan_residue",
        (*_TV, "slot"),
        "m/s",
        "plan channel: |velocity - plan velocity| of the watched vehicle",
        None,
    ),
    (
        "plan_threshold",
        (*_TV, "slot"),
        "m/s",
        "plan channel: threshold (J_v, or J_c near a corner)",
        None,
    ),
)


def _data(result: SimulationResult) -> dict[str, np.ndarray]:
    """The arrays of :data:`LAYOUT`, as ``_build_dataset`` puts them in the Dataset."""
    tr = result.traces
    return {
        "state": tr.state,
        "estimate": tr.estimate,
        "detector_position": tr.detector_position,
        "consistency": tr.consistency,
        "measured": tr.measured,
        "relative_range": tr.relative[..., 0],
        "relative_bearing": tr.relative[..., 1],
        "motor_force": tr.forces,
        "attitude_command": tr.command,
        "target": tr.target,
        "spacing_error": result.spacing_error(),
        "heading": tr.heading,
        "links": tr.links + 1,
        "role": tr.role,
        "residue": tr.residue,
        "residue_rms": tr.rms,
        "threshold": tr.threshold,
        "watched": tr.watched + 1,
        "alarm": tr.alarmed.astype(np.int8),
        "plan_residue": tr.plan_residue,
        "plan_threshold": tr.plan_threshold,
    }


def _coordinates(result: SimulationResult) -> list[tuple[str, str, Any, dict[str, str]]]:
    """Name, dimension, values and attributes of each coordinate, in the Dataset's order."""
    from formation_dfd.sensors.suite import CONSISTENCY_SENSORS, MEASURED_NAMES, MEASURED_UNITS
    from formation_dfd.vehicle.dynamics import STATE_NAMES, STATE_UNITS

    tr = result.traces
    return [
        ("time", "time", result.time, {"units": "s"}),
        ("vehicle", "vehicle", result.vehicles, {}),
        ("state_channel", "state_channel", list(STATE_NAMES), {}),
        ("state_units", "state_channel", list(STATE_UNITS), {}),
        ("sensor_channel", "sensor_channel", list(MEASURED_NAMES), {}),
        ("sensor_units", "sensor_channel", list(MEASURED_UNITS), {}),
        ("motor", "motor", [1, 2, 3, 4], {}),
        ("axis_pr", "axis_pr", ["pitch", "roll"], {}),
        ("axis_xy", "axis_xy", ["x", "y"], {}),
        ("consistency_sensor", "consistency_sensor", list(CONSISTENCY_SENSORS), {}),
        ("link", "link", np.arange(tr.links.shape[2]), {}),
        ("slot", "slot", np.arange(tr.residue.shape[2]), {}),
    ]


def _global_attributes(result: SimulationResult) -> dict[str, Any]:
    """The file's (and the Dataset's) attributes."""
    return {
        "title": f"formation-dfd run of scenario {result.scenario.name}",
        "scenario": result.scenario.name,
        "seed": result.seed,
        "status": result.status,
        "dt_s": result.scenario.dt,
        "z_axis": "positive down",
        "scenario_json": result.scenario.model_dump_json(),
    }


def write_traces(result: SimulationResult, path: str | Path) -> Path:
    """Write ``result``'s traces as NetCDF-4 to ``path`` (replaced if it exists); returns it.

    The calls are those of xarray's netcdf4 backend, in its order (global attributes, then the
    dimensions as the variables first use them, then each variable: created with its fill
    value, its attributes set, its data written with automatic masking off).
    """
    import netCDF4

    data = _data(result)
    coords = _coordinates(result)
    variables: list[tuple[str, tuple[str, ...], np.ndarray, dict[str, str]]] = []
    for name, dims, units, long_name, coordinates in LAYOUT:
        attrs = {"units": units, "long_name": long_name}
        if coordinates is not None:
            attrs["coordinates"] = coordinates
        variables.append((name, dims, np.asarray(data[name]), attrs))
    for name, dim, values, attrs in coords:
        variables.append((name, (dim,), np.asarray(values), attrs))
    sizes: dict[str, int] = {}
    for _, dims, values, _ in variables:
        for dim, size in zip(dims, values.shape, strict=True):
            sizes.setdefault(dim, size)
    out = Path(path)
    with netCDF4.Dataset(
        str(out), mode="w", format="NETCDF4", clobber=True, diskless=False, persist=False
    ) as nc:
        for key, value in _global_attributes(result).items():
            nc.setncattr(key, value)
        for dim, size in sizes.items():
            nc.createDimension(dim, size=size)
        for name, dims, values, attrs in variables:
            text = values.dtype.kind == "U"
            floating = values.dtype.kind == "f"
            var = nc.createVariable(
                varname=name,
                datatype=str if text else values.dtype,
                dimensions=dims,
                zlib=False,
                complevel=4,
                shuffle=True,
                fletcher32=False,
                contiguous=False,
                chunksizes=None,
                endian="native",
                least_significant_digit=None,
                fill_value=np.nan if floating else None,
            )
            var.setncatts(attrs)
            var.set_auto_maskandscale(False)
            var.set_auto_chartostring(False)
            var[...] = values
    return out
