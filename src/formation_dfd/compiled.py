"""The one Numba decorator of the package's compiled kernels, and their cache's freshness.

``error_model="numpy"``: a division by zero gives inf/NaN (caught by the simulator's finite-state
check and reported as a status) instead of raising, which lets LLVM drop a branch per division;
on the RK4 step this is 2.4× faster. ``cache=True`` keeps the machine code between sessions.

Numba decides whether a cached function is still fresh from its own source file alone. Our
kernels inline functions from other modules (the guidance laws, the dynamics, the faults), so
editing ``guidance/laws.py`` or upgrading the package over an old ``__pycache__`` would leave
the compiled fleet loop running the old code, silently. For this package's functions only, the
cache's source stamp is therefore a hash of every source file of the package (and of Numba's
version): any change recompiles everything, and nothing else in the process is affected.

The first run after such a change compiles the fleet loop, about 16 s on an idle 2-core
machine (up to 30 s on a loaded one): :func:`compile_notice` says so (only then), and
:func:`compile_for` lets the simulator compile before it starts its clock, so that the loop
time it reports is the loop's alone. What keeps that compilation short is in
:func:`loop_jit`.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import pickle
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TextIO

import numba
from numba.core import caching
from numba.core.registry import CPUDispatcher

PACKAGE_ROOT = Path(__file__).resolve().parent


def source_fingerprint(root: Path) -> str:
    """SHA-256 over the relative path and bytes of every ``*.py`` file under ``root``."""
    digest = hashlib.sha256(numba.__version__.encode())
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


@functools.cache
def package_fingerprint() -> str:
    """:func:`source_fingerprint` of this package, computed once per process."""
    return source_fingerprint(PACKAGE_ROOT)


class _PackageStamp:
    """Locator mixin: serve only this package's files, stamped with the whole package's hash."""

    @classmethod
    def from_function(cls, py_func, py_file):
        try:
            Path(py_file).resolve().relative_to(PACKAGE_ROOT)
        except (ValueError, OSError):
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        return package_fingerprint()


def _install_locators() -> bool:
    """Put package-stamped variants of Numba's file locators first; False if Numba has changed.

    Same places as Numba's own (``NUMBA_CACHE_DIR`` if set, else ``__pycache__`` beside the
    source, else the user-wide cache), only the stamp differs.
    """
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    bases = []
    for name in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator"):
        base = getattr(caching, name, None) or getattr(caching, "_" + name, None)
        if base is None or impl is None or not hasattr(impl, "_locator_classes"):
            return False
        bases.append(base)
    ours = [type(f"Package{b.__name__.lstrip('_')}", (_PackageStamp, b), {}) for b in bases]
    current = [c for c in impl._locator_classes if not issubclass(c, _PackageStamp)]
    impl._locator_classes = ours + current
    return True


def _tolerate_stale_indexes() -> bool:
    """Read an index that an older version of this package wrote as a cold cache.

    An index pickles the types of its signatures; after a module of this package is moved or
    renamed (an upgrade over an old ``__pycache__``), unpickling it raises before Numba reaches
    its stamp check, and the first call of the kernel fails. For this package's functions (whose
    stamp is :func:`package_fingerprint`) such an index is stale by construction: it is treated
    as empty and rewritten at the next save. Other packages' indexes are read as Numba reads them.
    """
    cache_file = getattr(caching, "IndexDataCacheFile", None)
    original = getattr(cache_file, "_load_index", None)
    if original is None or getattr(original, "_formation_dfd", False):
        return original is not None

    def _load_index(self):
        try:
            return original(self)
        except (ImportError, AttributeError, EOFError, pickle.UnpicklingError):
            if getattr(self, "_source_stamp", None) != package_fingerprint():
                raise
            return {}

    _load_index._formation_dfd = True  # type: ignore[attr-defined]
    cache_file._load_index = _load_index
    return True


PACKAGE_STAMPED_CACHE = _install_locators() and _tolerate_stale_indexes()
if not PACKAGE_STAMPED_CACHE:
    warnings.warn(
        f"formation_dfd: Numba {numba.__version__} has no cache locators this package knows; "
        "its cached kernels are checked against their own files only. After changing the "
        "package, delete the *.nbi and *.nbc files under its __pycache__ folders.",
        RuntimeWarning,
        stacklevel=1,
    )

jit = functools.partial(numba.njit, cache=True, error_model="numpy")


class _CompiledCodeOnly(CPUDispatcher):
    """A dispatcher compiled without its Python entry point (``no_cpython_wrapper``): called
    from Python it would jump to no code, so it raises TypeError instead."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        raise TypeError(
            f"{self.py_func.__module__}.{self.py_func.__qualname__} is compiled for the fleet "
            "loop only (no Python entry point); call it from compiled code"
        )


def loop_jit(*, inline: bool, python: bool, cache: bool | None = None) -> Callable[[Callable], Any]:
    """The decorator of the fleet loop's own compiled functions (the stages of
    ``simulation/kernel.py`` and ``onboard/detector.py``, and the helpers they call).

    ``inline``: a helper, inlined into each caller by LLVM; otherwise a stage, a function of
    its own. ``python``: callable from Python too (the engine, the tests, the onboard
    ``PairDetector``); otherwise compiled code only. ``cache``: keep its machine code on disk
    (default: what Python calls; also a stage that a second process compiles while this one
    compiles the others, ``simulation.compile_loop``).

    What the first compilation of the loop costs is mostly Numba typing and lowering each
    function and LLVM optimising each library; the options below (with
    ``simulation.compile_loop``'s second process) are what halved it on the README's 2-core
    machine (20 s -> 9 s, measured interleaved), with the same bits and a faster loop:

    * No Numba reference counting (``_nrt=False``, a Numba compiler flag): the loop allocates
      nothing (the engine hands it every array), so the atomic incref/decref pairs that Numba
      otherwise emits for every array argument at every vehicle are only cost (the guidance
      and autopilot stage: 550 -> 195 ns per vehicle-step) and more code to compile.
    * A helper is compiled once, as a function of its own, and LLVM inlines it into every
      caller (``forceinline``: LLVM's alwaysinline). Numba's ``inline="always"`` gives the
      same machine code, but copies the helper's Numba IR into each call site and types it
      again there (the RK4 derivative into its four stages, the guidance into its stage).
    * A function only compiled code calls gets no Python entry point (``no_cpython_wrapper``):
      for a stage taking the loop's namedtuples that wrapper, which unboxes a hundred arrays,
      was a large part of its compilation. No C-callback wrapper for any
      (``no_cfunc_wrapper``): only ``numba.cfunc`` would use it.
    * Only what Python calls is cached on disk: the loop's cache entry holds the machine code
      of everything it calls, so an entry for a stage would be written, and looked for on every
      first compilation, never to be read.
    """
    options: dict[str, Any] = {"error_model": "numpy", "_nrt": False, "no_cfunc_wrapper": True}
    if inline:
        options["forceinline"] = True
    if not python:
        options["no_cpython_wrapper"] = True

    def decorate(func: Callable) -> Any:
        dispatcher = numba.njit(cache=python if cache is None else cache, **options)(func)
        if not python:
            dispatcher.__class__ = _CompiledCodeOnly
        return dispatcher

    return decorate


jit_stage = loop_jit(inline=False, python=False)  # a stage of the loop (all vehicles a step)
jit_inline = loop_jit(inline=True, python=True)  # a helper of the loop that Python calls too
jit_internal = loop_jit(inline=True, python=False)  # a helper of the loop's code only
jit_stage_cached = loop_jit(inline=False, python=False, cache=True)  # see compile_loop


COMPILE_MESSAGE = "compiling the simulation loop (first run only, 10–30 s)"
_SPINNER = "|/-\\"


def cache_is_warm(dispatcher: Any) -> bool:
    """Whether calling ``dispatcher`` needs no compilation: it has machine code in this process,
    or its on-disk cache holds code stamped for the current sources and this machine.

    The disk check reads the index Numba itself reads (stamp first, then one entry per
    signature and target); an unreadable or unknown cache layout counts as cold.
    """
    if dispatcher.overloads:
        return True
    try:
        index = dispatcher._cache._cache_file._load_index()
        machine = dispatcher.targetctx.codegen().magic_tuple()
    except Exception:  # a Numba without this layout, or an unreadable index: assume cold
        return False
    return any(key[1] == machine for key in index)


def compile_for(dispatcher: Any, args: Sequence[Any]) -> None:
    """Compile ``dispatcher`` (or load it from the cache) for the types of ``args``, as the
    call ``dispatcher(*args)`` would, without calling it."""
    dispatcher.compile(tuple(dispatcher.typeof_pyval(a) for a in args))


@contextlib.contextmanager
def compile_notice(dispatcher: Any, stream: TextIO | None = None) -> Iterator[None]:
    """Around code whose first call of ``dispatcher`` may compile it: say so on ``stream``.

    Nothing is said if the cache is warm. Otherwise :data:`COMPILE_MESSAGE`, one line; on a
    terminal the line also shows the seconds elapsed and a spinner until the compilation ends,
    then how long it took.
    """
    stream = sys.stderr if stream is None else stream
    if cache_is_warm(dispatcher):
        yield
        return
    if not stream.isatty():
        print(COMPILE_MESSAGE, file=stream, flush=True)
        yield
        return
    done = threading.Event()
    spinner = threading.Thread(
        target=_spin, args=(dispatcher, stream, done), name="compile-notice", daemon=True
    )
    spinner.start()
    try:
        yield
    finally:
        done.set()
        spinner.join()


def _spin(dispatcher: Any, stream: TextIO, done: threading.Event) -> None:
    """Redraw the notice every 0.2 s until ``dispatcher`` has code or ``done`` is set.

    The first drawing waits one period, so that a line the caller prints on entering the
    context (``identify``'s progress) comes out whole, before the notice's line.
    """
    start = time.monotonic()
    frame = 0
    while not done.wait(0.2) and not dispatcher.overloads:
        elapsed = time.monotonic() - start
        stream.write(f"\r{COMPILE_MESSAGE} {_SPINNER[frame % len(_SPINNER)]} {elapsed:3.0f} s")
        stream.flush()
        frame += 1
    end = "compiled in" if dispatcher.overloads else "stopped after"
    stream.write(f"\r{COMPILE_MESSAGE}: {end} {time.monotonic() - start:.0f} s\n")
    stream.flush()
