"""traces.nc, written with netCDF4 directly, is the file xarray's netcdf4 engine writes of
``result.dataset``: the same layout and attributes, the data bit for bit, the same bytes."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from formation_dfd.results.traces_file import write_traces
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate


@pytest.fixture(
    scope="module",
    params=["faults and detectors", "no detectors"],
)
def result(request):
    sc = load_scenario("paper").override(duration=155.0)  # past the faults at 150 s
    if request.param == "no detectors":  # no slot: a dimension of length 0
        sc = sc.override(detection={"enabled": False})
    return simulate(sc, seed=0)


@pytest.fixture(scope="module")
def files(result, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("traces")
    ours, theirs = tmp / "ours.nc", tmp / "xarray.nc"
    write_traces(result, ours)
    result.dataset.to_netcdf(theirs, engine="netcdf4")
    return ours, theirs


def _layout(path):
    """Everything netCDF4 tells of a file: dimensions, attributes (values and types), and per
    variable its type, dimensions, storage, filters, byte order, attributes and raw bytes."""
    import netCDF4

    def attrs(obj):
        return [(k, type(v).__name__, np.asarray(v).tobytes()) for k, v in obj.__dict__.items()]

    with netCDF4.Dataset(path) as nc:
        out = {
            "format": nc.data_model,
            "dimensions": [(k, len(d), d.isunlimited()) for k, d in nc.dimensions.items()],
            "attributes": attrs(nc),
            "variables": [],
        }
        for name, var in nc.variables.items():
            var.set_auto_maskandscale(False)
            data = var[...]
            raw = data.tobytes() if var.dtype is not str else "\0".join(data.ravel().tolist())
            out["variables"].append(
                (
                    name,
                    str(var.dtype),
                    var.dimensions,
                    var.chunking(),
                    var.filters(),
                    var.endian(),
                    attrs(var),
                    raw,
                )
            )
    return out


def test_the_layout_attributes_and_data_are_xarrays(files):
    ours, theirs = (_layout(p) for p in files)
    for key in ("format", "dimensions", "attributes"):
        assert ours[key] == theirs[key], key
    assert [v[0] for v in ours["variables"]] == [v[0] for v in theirs["variables"]]
    for mine, other in zip(ours["variables"], theirs["variables"], strict=True):
        assert mine == other, mine[0]


def test_the_file_is_byte_for_byte_xarrays(files):
    # Same netCDF4 and HDF5 calls in the same order: the same bytes (HDF5 records no time).
    ours, theirs = (p.read_bytes() for p in files)
    assert ours == theirs


def test_read_back_it_is_the_results_dataset(result, files):
    with xr.open_dataset(files[0]) as ds:
        xr.testing.assert_identical(ds.load(), result.dataset)
