"""Malformed input at the front door: every command refuses it in one line, exit 2, writing
nothing, and before any simulation (so hundreds of generated cases cost seconds).

Each strategy generates a class of bad input (issue 10, items 2 and 3), not one case: values
that are not finite, counts that overflow or cannot fit, ids written two ways, vehicles that
cannot hover, files that are not UTF-8 text or nest without end, parameters of the first-order
example and of the identification outside the ranges where their figures are finite.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd.cli import main

NOT_FINITE = st.sampled_from([float("nan"), float("inf"), float("-inf")])


def _toml_value(value: object) -> str:
    """``value`` in TOML (floats by repr: TOML spells nan, inf and -inf the same)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def _toml(table: dict[str, object]) -> str:
    """A scenario file from ``{"key": value, "section.key": value, ...}`` (one level deep)."""
    top = [f"{k} = {_toml_value(v)}" for k, v in table.items() if "." not in k]
    sections: dict[str, list[str]] = {}
    for key, value in table.items():
        if "." in key:
            section, name = key.split(".", 1)
            sections.setdefault(section, []).append(f"{name} = {_toml_value(value)}")
    lines = top + [f"[{s}]\n" + "\n".join(body) for s, body in sections.items()]
    return "\n".join(lines) + "\n"


def _refused(argv: list[str], out: Path) -> str:
    """Run ``main(argv)`` in-process; assert exit 2, one line on stderr, ``out`` not written."""
    err = io.StringIO()
    with warnings.catch_warnings():
        # A numerical warning printed on the way would be a second line.
        warnings.simplefilter("error", RuntimeWarning)
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            status = main(argv)
    lines = err.getvalue().splitlines()
    assert status == 2, (argv, err.getvalue())
    assert len(lines) == 1 and "Traceback" not in lines[0], (argv, lines)
    assert not out.exists(), argv
    return lines[0]


def _out_option(command: str, out: Path) -> str:
    """What a command writes to: ``show`` a file (--write), the others a folder (--out)."""
    return f"--write={out}" if command == "show" else f"--out={out}"


def _refuse_file(command: str, text: str | bytes, extra: tuple[str, ...] = ()) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.toml"
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text, encoding="utf-8")
        out = Path(tmp) / "out"
        return _refused([command, str(path), *extra, _out_option(command, out)], out)


def _refuse_options(command: str, options: list[str]) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        return _refused([command, *options, _out_option(command, out)], out)


# Every float key of the schema (a sample from every section; the type is one for all).
FLOAT_KEYS = (
    "duration",
    "dt",
    "record_interval",
    "trajectory.speed",
    "trajectory.side",
    "trajectory.heading",
    "vehicle.mass",
    "vehicle.buoyancy",
    "vehicle.drag_x",
    "vehicle.cant_angle",
    "vehicle.motor_max",
    "autopilot.tilt_p",
    "autopilot.yaw_reference",
    "autopilot.tilt_limit",
    "guidance.kp",
    "guidance.angle",
    "guidance.altitude",
    "guidance.spacing",
    "guidance.feedforward_window",
    "navigation.position_q",
    "navigation.relative_q",
)

SCENARIO_COMMANDS = st.sampled_from(["run", "show"])


@settings(max_examples=120)
@given(command=SCENARIO_COMMANDS, key=st.sampled_from(FLOAT_KEYS), value=NOT_FINITE)
def test_non_finite_numbers_are_refused(command, key, value):
    line = _refuse_file(command, _toml({key: value}))
    assert key in line and "finite" in line


@settings(max_examples=60)
@given(
    command=SCENARIO_COMMANDS,
    where=st.sampled_from(["guidance.kappa", "faults"]),
    bad=st.one_of(
        st.booleans(),
        st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=4),
        NOT_FINITE,
    ),
)
def test_lists_of_numbers_take_numbers_only(command, where, bad):
    if where == "guidance.kappa":
        text = _toml({"guidance.kappa": [0.3, bad]})
    else:
        text = (
            "[[faults]]\nvehicle = 2\ntime = 10.0\nkind = 'polynomial'\n"
            f"coefficients = [0.0, {_toml_value(bad)}]\n"
        )
    line = _refuse_file(command, text)
    assert ("kappa[1]" if where == "guidance.kappa" else "coefficients[1]") in line


@settings(max_examples=100)
@given(
    command=SCENARIO_COMMANDS,
    case=st.one_of(
        st.tuples(st.just("duration"), st.floats(1e8, 1e308)),
        st.tuples(st.just("record_interval"), st.floats(1e8, 1e308)),
        st.tuples(st.just("sensors.gps.period"), st.floats(1e8, 1e308)),
        st.tuples(st.just("dt"), st.floats(5e-324, 1e-12)),  # duration 1 s: too many steps
        st.tuples(st.just("duration"), st.floats(1e-300, 4e-3)),  # under one step dt
    ),
)
def test_step_counts_out_of_range_are_refused(command, case):
    key, value = case
    if key == "sensors.gps.period":
        text = f"[sensors]\ngps = {{sigma = 1.0, period = {value!r}}}\n"
    elif key == "dt":
        text = _toml({"dt": value, "duration": 1.0, "record_interval": 1.0})
    else:
        text = _toml({key: value})
    line = _refuse_file(command, text)
    assert ("duration" if key == "dt" else key) in line
    assert "steps" in line or "step dt" in line


@settings(max_examples=80)
@given(
    command=SCENARIO_COMMANDS,
    case=st.one_of(
        st.tuples(st.just("navigation.position_q"), st.floats(1e30, 1e308)),
        st.tuples(st.just("navigation.position_q"), st.floats(5e-324, 1e-30)),
        st.tuples(st.just("navigation.attitude_q"), st.floats(1e30, 1e308)),
        st.tuples(st.just("sensors.gps.sigma"), st.floats(1e20, 1e308)),
        st.tuples(st.just("sensors.sonar.sigma"), st.floats(1e20, 1e308)),
    ),
)
def test_filters_that_cannot_be_computed_are_refused(command, case):
    key, value = case
    if key.startswith("sensors."):
        sensor = key.split(".")[1]
        period = 1.0 if sensor == "gps" else 0.02
        text = f"[sensors]\n{sensor} = {{sigma = {value!r}, period = {period}}}\n"
    else:
        text = _toml({key: value})
    line = _refuse_file(command, text)
    assert key in line and "noise ratio" in line


@settings(max_examples=60)
@given(
    command=SCENARIO_COMMANDS,
    case=st.one_of(
        st.tuples(st.just("seed"), st.integers(2**64, 2**80)),
        st.tuples(st.just("seed"), st.integers(-(2**80), -1)),
        st.tuples(st.just("n_vehicles"), st.integers(10**8, 2**63)),
        st.tuples(st.just("vehicle.motor_max"), st.floats(1e-6, 1.43)),
        st.tuples(st.just("vehicle.mass"), st.floats(2.1, 1e12)),
        st.tuples(st.just("trajectory.side"), st.floats(4.5e307, 1.7e308)),
        st.tuples(st.just("trajectory.speed"), st.floats(4.5e305, 1.7e308)),
        st.tuples(st.just("guidance.spacing"), st.floats(2e307, 1.7e308)),
    ),
)
def test_counts_and_physics_out_of_range_are_refused(command, case):
    key, value = case
    line = _refuse_file(command, _toml({key: value}))
    assert key.replace("vehicle.mass", "vehicle.motor_max") in line


@settings(max_examples=40)
@given(
    command=SCENARIO_COMMANDS,
    key=st.one_of(st.from_regex(r"0[0-9]{1,3}", fullmatch=True), st.sampled_from([" 3", "+3"])),
)
def test_vehicle_ids_written_two_ways_are_refused(command, key):
    text = f'[graph]\nlinks = {{ "3" = [1], "{key}" = [2] }}\n'
    assert "graph.links" in _refuse_file(command, text)


@settings(max_examples=40)
@given(command=SCENARIO_COMMANDS, body=st.binary(max_size=64).map(lambda b: b"\xff" + b))
def test_files_that_are_not_utf8_text_are_refused(command, body):
    assert "not a text file in UTF-8" in _refuse_file(command, body)


@settings(max_examples=30)
@given(
    command=SCENARIO_COMMANDS,
    key=st.sampled_from(["a", "description", "trajectory.points"]),
    depth=st.integers(10, 5000),
    nest=st.sampled_from([("[", "]", ""), ("{b = ", "}", "1")]),
)
def test_deeply_nested_files_are_refused(command, key, depth, nest):
    # Shallow ones reach the schema (a wrong type, or the unknown key ``a``), deep ones stop
    # the TOML reader.
    opening, closing, core = nest
    section, _, name = key.rpartition(".")
    value = opening * depth + core + closing * depth
    _refuse_file(command, (f"[{section}]\n" if section else "") + f"{name} = {value}\n")


@settings(max_examples=60)
@given(
    case=st.one_of(
        st.tuples(st.just("--duration"), st.one_of(NOT_FINITE, st.floats(1e8, 1e308))),
        st.tuples(st.just("--seed"), st.integers(2**64, 2**90)),
        st.tuples(st.just("--vehicles"), st.integers(10**8, 10**18)),
        st.tuples(st.just("--fault"), st.integers(10, 10**6).map(lambda v: f"{v}@100")),
        st.tuples(st.just("--fault"), NOT_FINITE.map(lambda t: f"2@{t}")),
    ),
    command=SCENARIO_COMMANDS,
)
def test_run_and_show_options_out_of_range_are_refused(command, case):
    option, value = case
    _refuse_options(command, ["paper", f"{option}={value}"])


FIRST_ORDER_OUT_OF_RANGE = st.one_of(
    st.tuples(st.just("--a"), st.one_of(st.floats(1e3, 1e308, exclude_min=True), NOT_FINITE)),
    st.tuples(st.just("--a"), st.floats(-1e308, 1e-3, exclude_max=True)),
    st.tuples(st.just("--a-tilde"), st.floats(1e3, 1e308)),  # a + a~ beyond 1e3 1/s
    st.tuples(st.just("--a-tilde"), st.floats(-1e308, -0.999001)),  # a + a~ below 1e-3 1/s
    st.tuples(st.just("--Lo"), st.one_of(st.floats(1e3, 1e308, exclude_min=True), NOT_FINITE)),
    st.tuples(st.just("--tau"), st.floats(-1e308, 1e-2, exclude_max=True)),
    st.tuples(st.just("--tau"), st.floats(1e3, 1e308, exclude_min=True)),
    st.tuples(st.just("--tau-f"), st.one_of(st.floats(1e3, 1e308, exclude_min=True), NOT_FINITE)),
    st.tuples(st.just("--tau-f"), st.floats(0.0, 1e-2, exclude_max=True)),
    st.tuples(st.just("--e-bar"), st.one_of(st.floats(1e6, 1e308, exclude_min=True), NOT_FINITE)),
)


@settings(max_examples=100)
@given(case=FIRST_ORDER_OUT_OF_RANGE)
def test_first_order_values_out_of_range_are_refused(case):
    option, value = case
    line = _refuse_options("first-order", [f"{option}={value!r}", "--no-team"])
    assert option in line


@settings(max_examples=60)
@given(
    case=st.one_of(
        st.tuples(st.just("--duration"), st.floats(-1e308, 9.99)),
        st.tuples(st.just("--duration"), st.one_of(NOT_FINITE, st.floats(1e8, 1e308))),
        st.tuples(st.just("--seeds"), st.integers(2**64, 2**90)),
        st.tuples(st.just("--seeds"), st.integers(-(2**90), -1)),
    )
)
def test_identify_options_out_of_range_are_refused(case):
    option, value = case
    line = _refuse_options("identify", ["paper", f"{option}={value!r}"])
    assert option.lstrip("-").rstrip("s") in line


@settings(max_examples=20)
@given(key=st.sampled_from(FLOAT_KEYS), value=NOT_FINITE)
def test_identify_refuses_a_bad_scenario_file(key, value):
    assert key in _refuse_file("identify", _toml({key: value}))


# ------------------------------------------------------------------ the real console script
CONSOLE_CASES = [
    ("run", "binary"),
    ("show", "deep"),
    ("first-order", "--a=1e308"),
    ("identify", "--duration=1"),
]


@pytest.mark.skipif(shutil.which("formation-dfd") is None, reason="console script not installed")
def test_the_console_script_refuses_in_one_line(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[2] / "src")}
    (tmp_path / "binary.toml").write_bytes(b"\x00\xff\xfe binary")
    (tmp_path / "deep.toml").write_text("a = " + "[" * 1000 + "]" * 1000 + "\n")
    procs = []
    for command, what in CONSOLE_CASES:
        out = tmp_path / f"out-{command}"
        if what.startswith("--"):
            argv = [command, *(["paper"] if command == "identify" else []), what]
        else:
            argv = [command, str(tmp_path / f"{what}.toml")]
        # Started together: each pays the interpreter's start-up, not the others'.
        procs.append(
            (
                out,
                subprocess.Popen(
                    ["formation-dfd", *argv, _out_option(command, out)],
                    env=env,
                    cwd=tmp_path,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                    text=True,
                ),
            )
        )
    for out, proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 2, err
        assert len(err.splitlines()) == 1 and "Traceback" not in err, err
        assert not out.exists()


# ------------------------------------------------------------------ the edges of what is accepted
def test_first_order_figures_are_finite_at_the_edges_of_the_ranges():
    from formation_dfd.detection import first_order as fo

    # The corner that failed one decade further out (Lambda_H rounded to 0 with tau = 1e-3 s).
    (slow, _), (short, _) = fo.RATE_RANGE, fo.TIME_RANGE
    p = fo.FirstOrderParams(
        a=slow, a_tilde=0.0, lo=0.0, tau_f=fo.TIME_RANGE[1], tau=short, e_bar=fo.E_BAR_MAX
    )
    f = fo.figures(p)
    assert f.lambda_h > 0.0
    assert all(math.isfinite(v) for v in (f.hinf_norm, f.threshold, f.min_detectable_fault))


def test_identify_refuses_a_fit_that_is_not_finite():
    from formation_dfd.errors import ScenarioError
    from formation_dfd.identification.fit import FitResult
    from formation_dfd.identification.fleet import _require_finite

    fit = FitResult(
        omega=0.3, xi=0.8, rmse=0.0, max_error=0.0, r2=math.nan, r2_tracking=1.0,
        velocity0=(0.0, 0.0), n_samples=21, n_axes=2, t_start=0.0, t_end=2.0, vehicle=8,
    )  # fmt: skip
    with pytest.raises(ScenarioError, match="vehicle 8 has r2 = nan"):
        _require_finite([fit], "printed_ideal", 2.0)
    _require_finite([FitResult(**{**fit.__dict__, "r2": 0.9})], "printed_ideal", 2.0)
