"""The ``Examples`` of the public API's docstrings run as written (issue 18, item 5).

Each public function and class of ``formation_dfd.__all__``, each public method of those
classes and each command's Python function (:mod:`formation_dfd.workflows`) carries one short
example; this module runs every example of the modules that define them with :mod:`doctest`
(a module's run takes its classes' methods too), so an example that no longer matches the code
fails the suite. Examples are short (a two-vehicle, two-second flight at most); the Numba loop's
compilation is shared with the rest of the suite (one process).
"""

from __future__ import annotations

import doctest
import functools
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


# Public methods whose example is still to be written (none now): a name here must lack its
# Examples section, so that it leaves the list as soon as the example is written.
PENDING_METHODS: frozenset[str] = frozenset()


def _public_methods(classes: dict[str, type]) -> dict[str, object]:
    """The public methods of ``classes`` that this package defines, by ``path.name``.

    Plain, class and static methods without a leading underscore, found along each class's MRO
    in the classes of ``formation_dfd`` only (pydantic's ``BaseModel``, ``object`` and what
    ``dataclass`` generates, all dunder, are left out). Properties are attributes, not
    methods: the class's own example shows them.
    """
    out: dict[str, object] = {}
    for path, cls in classes.items():
        seen: set[str] = set()
        for base in cls.__mro__:
            if not base.__module__.startswith("formation_dfd."):
                continue
            for name, value in vars(base).items():
                if name.startswith("_") or name in seen:
                    continue
                seen.add(name)
                function = getattr(value, "__func__", value)  # classmethod, staticmethod
                if inspect.isfunction(function):
                    out[f"{path}.{name}"] = function
    return out


PUBLIC = _public_objects()
METHODS = _public_methods({p: obj for p, obj in PUBLIC.items() if inspect.isclass(obj)})
MODULES = sorted({obj.__module__ for obj in (*PUBLIC.values(), *METHODS.values())})


@pytest.mark.parametrize("path", sorted(PUBLIC))
def test_public_name_has_an_example(path):
    doc = inspect.getdoc(PUBLIC[path]) or ""
    assert "Examples\n--------" in doc and ">>> " in doc, f"{path}: no Examples section"


@functools.cache
def _doctest_names(module: str) -> frozenset[str]:
    """The names of the docstrings with examples that :func:`test_examples_run` runs."""
    found = doctest.DocTestFinder(exclude_empty=True).find(importlib.import_module(module), module)
    return frozenset(t.name for t in found if t.examples)


@pytest.mark.parametrize("path", sorted(METHODS))
def test_public_method_has_an_example(path):
    method = METHODS[path]
    doc = inspect.getdoc(method) or ""
    has_example = "Examples\n--------" in doc and ">>> " in doc
    if path in PENDING_METHODS:
        # Fails once the example is written, so that the name leaves the list.
        assert not has_example, f"{path} has its example now: remove it from PENDING_METHODS"
        return
    assert has_example, f"{path}: no Examples section"
    # ... and test_examples_run runs it: doctest's search of the module reaches the method.
    name = f"{method.__module__}.{method.__qualname__}"
    assert name in _doctest_names(method.__module__), f"{path}: doctest does not find {name}"


def test_pending_methods_exist():
    """Every pending name is a public method still (a renamed one must leave the list)."""
    assert PENDING_METHODS <= set(METHODS), sorted(PENDING_METHODS - set(METHODS))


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
