"""This package's version (its one source) and the versions of the libraries behind a result,
for the records that results carry."""

from __future__ import annotations

import platform
from collections.abc import Iterable

__all__ = ["NUMERICAL_LIBRARIES", "__version__", "library_versions", "package_version"]

__version__ = "0.1.0"
"""The package's version: ``pyproject.toml`` reads it from here (``[tool.setuptools.dynamic]``)."""

# What computes this package's numbers (the simulator, the LMIs, the H∞ norms).
NUMERICAL_LIBRARIES = ("numpy", "scipy", "numba", "cvxpy", "clarabel", "control", "slycot")


def library_versions(names: Iterable[str] = NUMERICAL_LIBRARIES) -> dict[str, str]:
    """Python's version and each installed distribution's (``"not installed"`` if absent)."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def package_version() -> str:
    """The installed distribution's version; :data:`__version__` if the source is not installed."""
    from importlib import metadata

    try:
        return metadata.version("formation-dfd")
    except metadata.PackageNotFoundError:
        return __version__
