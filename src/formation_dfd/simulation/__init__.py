"""The simulation engine: the compiled fleet loop and its Python front.

Its public names are imported on first use (:mod:`formation_dfd.lazy_exports`): a module of
this package that needs no Numba (``detector_tables``, which a pickled run refers to) is
imported without the engine.
"""

from formation_dfd.lazy_exports import lazy_exports

__all__ = ["prepare", "simulate"]

_ORIGINS = {name: "formation_dfd.simulation.engine" for name in __all__}

__getattr__, __dir__ = lazy_exports(globals(), _ORIGINS)
