"""The built-in scenarios by name: TOML files of the package, listed without the schema.

Listing them needs no pydantic, NumPy or Numba (which the schema imports, 1 s): the parser of
``formation-dfd run`` names them in its help, and ``run --out`` starts drawing its figures'
process before those imports (:mod:`formation_dfd.plots.figure_worker`).
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["BUILTIN_DIR", "builtin_scenarios"]

BUILTIN_DIR = Path(__file__).parent / "builtin"


def builtin_scenarios() -> tuple[str, ...]:
    """Names of the scenarios shipped with the package.

    Returns
    -------
    tuple of str
        Sorted names, each of which :func:`formation_dfd.load_scenario` accepts.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> "paper" in fd.builtin_scenarios()
    True
    """
    return tuple(sorted(p.stem for p in BUILTIN_DIR.glob("*.toml")))
