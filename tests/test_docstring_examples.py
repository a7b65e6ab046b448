"""The ``Examples`` of the public API's docstrings run as written (issue 18, item 5).

Each public function and class of ``formation_dfd.__all__`` and each command's Python function
(:mod:`formation_dfd.workflows`) carries one short example; this module runs every example of
the modules that define them with :mod:`doctest`, so an example that no longer matches the code
fails the suite. Examples are short (a two-vehicle, two-second flight at most); the Numba loop's
compilation is shared with the rest of the suite (one process).
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import io

import pytest

import formation_dfd as fd

# Each command's Python function (the CLI's thin layer calls it), beside formation_dfd.__all__.
COMMAND_FUNCTIONS = (
    "formation_dfd.workflows.run.save_run",
    "formation_dfd.workflows.first_order.run_first_order",
    "formation_dfd.workflows.identify.identify",
    "formation_dfd.workflows.identify.identify_telemetry",
    "formation_dfd.workflows.design.design",
    "formation_dfd.workflows.design.design_plant",
    "formation_dfd.workflows.thresholds.calibrate_thresholds",
    "formation_dfd.workflows.telemetry_thresholds.calibrate_from_telemetry",
    "formation_dfd.workflows.detect.detect_telemetry",
    "formation_dfd.workflows.analyze.analyze_campaign",
)


def _public_objects() -> dict[str, object]:
    """Every public function and class (errors aside) by the path users call it by."""
    out: dict[str, object] = {}
    for name in fd.__all__:
        obj = getattr(fd, name)
        is_error = inspect.isclass(obj) and issubclass(obj, BaseException)
        if inspect.isfunction(obj) or (inspect.isclass(obj) and not is_error):
            out[f"formation_dfd.{name}"] = obj
    for path in COMMAND_FUNCTIONS:
        module, _, name = path.rpartition(".")
        out[path] = getattr(importlib.import_module(module), name)
    return out


PUBLIC = _public_objects()
MODULES = sorted({obj.__module__ for obj in PUBLIC.values()})


@pytest.mark.parametrize("path", sorted(PUBLIC))
def test_public_name_has_an_example(path):
    doc = inspect.getdoc(PUBLIC[path]) or ""
    assert "Examples\n--------" in doc and ">>> " in doc, f"{path}: no Examples section"


@pytest.mark.parametrize("module", MODULES)
def test_examples_run(module, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # an example that writes a file writes it here
    mod = importlib.import_module(module)
    finder = doctest.DocTestFinder(exclude_empty=True)
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    runner = doctest.DocTestRunner(optionflags=flags)
    report = io.StringIO()
    tests = [t for t in finder.find(mod, module) if t.examples]
    assert tests, f"{module}: no examples found"
    for test in tests:
        runner.run(test, out=report.write)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, report.getvalue()
