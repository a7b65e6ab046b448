"""The site's reference pages, written from the code at each build (never by hand).

* ``api/public.rst``: every name of ``formation_dfd.__all__``, by kind, one page each
  (autosummary), in the package's order;
* ``api/modules.rst``: every module of the package, one page each, recursively (autosummary);
* ``cli.rst``: every command of ``formation_dfd.cli.COMMANDS``, its options read from its
  argparse parser (sphinx-argparse) and its examples (the parser's epilog) verbatim.

A new public name, module or command is therefore on the site at the next build. The pages are
written only when their text changes, so an incremental build rereads nothing else.

A reference to a public name by the path users import it from (``formation_dfd.simulate``,
or bare ``simulate`` in a signature whose annotation was a string) resolves to its page
(:func:`resolve_public_alias`), as does a defining path (``formation_dfd.simulation.engine.
simulate``) to the module page that documents it.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import textwrap
from pathlib import Path

from sphinx.application import Sphinx
from sphinx.util.nodes import make_refnode

GENERATED = ("api/public.rst", "api/modules.rst", "cli.rst")


def _write(path: Path, text: str) -> None:
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def _kind(obj: object) -> str:
    if inspect.isclass(obj) and issubclass(obj, BaseException):
        return "Errors"
    if inspect.isclass(obj):
        return "Classes"
    if callable(obj):
        return "Functions"
    raise TypeError(f"formation_dfd.{obj!r}: neither a class nor a function")


def public_page() -> str:
    import formation_dfd as fd

    groups: dict[str, list[str]] = {"Functions": [], "Classes": [], "Errors": []}
    for name in fd.__all__:
        if not name.startswith("__"):
            groups[_kind(getattr(fd, name))].append(name)
    title = "The public API: ``formation_dfd``"
    out = [
        title,
        "=" * len(title),
        "",
        "Every name of ``formation_dfd.__all__``, imported on first use: ``import "
        "formation_dfd as fd``, then ``fd.simulate(...)``. Each is documented on the page of "
        "the module that defines it (:doc:`modules`); ``formation_dfd.NAME`` is the same "
        "object. ``fd.__version__`` is the package's version.",
        "",
        ".. automodule:: formation_dfd",
        "   :no-members:",
        "   :no-index:",
        "",
        ".. currentmodule:: None",
    ]
    for kind, names in groups.items():
        out += ["", kind, "-" * len(kind), "", ".. autosummary::", ""]
        out += [f"   ~{_defining_path(fd, n)}" for n in names]
    return "\n".join(out) + "\n"


def modules_page() -> str:
    import formation_dfd as fd

    subpackages = [m.name for m in pkgutil.iter_modules(fd.__path__, prefix="formation_dfd.")]
    title = "Modules"
    out = [
        title,
        "=" * len(title),
        "",
        "Every module of the package, in the rooms of :doc:`../architecture`: its docstring "
        "(the why, the paper's equations) and each of its public functions and classes.",
        "",
        ".. autosummary::",
        "   :toctree: generated",
        "   :recursive:",
        "",
    ]
    out += [f"   {m}" for m in sorted(subpackages)]
    return "\n".join(out) + "\n"


def cli_page() -> str:
    from formation_dfd.cli import COMMANDS, PROG, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    title = "Command line: ``formation-dfd``"
    out = [
        title,
        "=" * len(title),
        "",
        "Read from the command's own argparse parsers (``formation_dfd.cli.build_parser``) at "
        "each build: the same text as ``formation-dfd COMMAND --help``. Each command is a thin "
        "layer over one Python function (:doc:`api/public`).",
        "",
        ".. argparse::",
        "   :module: formation_dfd.cli",
        "   :func: build_parser",
        f"   :prog: {PROG}",
        "   :nosubcommands:",
        "   :noepilog:",
        "",
        "::",
        "",
        textwrap.indent(parser.epilog, "   "),
    ]
    for command in COMMANDS:
        heading = f"``{PROG} {command.name}``"
        out += ["", heading, "-" * len(heading), ""]
        out += [
            f"{command.summary[0].upper()}{command.summary[1:]}. Module: :mod:`{command.module}`.",
            "",
        ]
        out += [
            ".. argparse::",
            "   :module: formation_dfd.cli",
            "   :func: build_parser",
            f"   :prog: {PROG}",
            f"   :path: {command.name}",
            "   :noepilog:",
            "   :nodescription:",
            "",
        ]
        epilog = sub.choices[command.name].epilog
        if epilog:
            out += ["::", "", textwrap.indent(epilog, "   "), ""]
    return "\n".join(out) + "\n"


def write_pages(srcdir: Path) -> None:
    """Write the generated pages into the source folder ``srcdir`` (where changed)."""
    for rel, text in zip(GENERATED, (public_page(), modules_page(), cli_page()), strict=True):
        _write(srcdir / rel, text)


def resolve_public_alias(app: Sphinx, env, node, contnode):
    """A reference Sphinx did not find among our objects, found where a reader would look.

    ``formation_dfd.NAME`` (or a bare ``NAME``) of ``__all__``: the module page of the object
    it is; a short or partial path (``kernel.simulate_kernel``, ``fly``, written relative to
    the docstring's module): the one documented object whose full name ends with it (Sphinx's
    own fuzzy search, which it applies only to targets written with a leading dot).
    """
    if node.get("refdomain") != "py":
        return None
    import formation_dfd as fd

    target = node["reftarget"].lstrip(".~")
    domain = env.get_domain("py")
    name = target.removeprefix("formation_dfd.")
    if name in fd.__all__ and not name.startswith("__"):
        candidates = [_defining_path(fd, name)]
    elif target.startswith("formation_dfd.") and (defined := _defined_at(target)):
        candidates = [defined]  # a re-export (formation_dfd.scenarios.load_scenario)
    else:
        module = node.get("py:module") or ""
        candidates = [f"{module}.{target}"] if module else []
        candidates += [
            full
            for full in domain.objects
            if full.startswith("formation_dfd.") and full.endswith("." + target)
        ]
    found = list(dict.fromkeys(c for c in candidates if c in domain.objects))
    if len(found) != 1:
        return None
    entry = domain.objects[found[0]]
    docname, node_id = entry.docname, entry.node_id
    return make_refnode(app.builder, node["refdoc"], docname, node_id, contnode, found[0])


def _defined_at(target: str) -> str | None:
    """Where the object at the dotted path ``target`` is defined, if it can be imported."""
    module_name, _, attr = target.rpartition(".")
    try:
        obj = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError):
        return None
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    return f"{module}.{qualname}" if module and qualname else None


def _defining_path(fd, name: str) -> str | None:
    obj = getattr(fd, name)
    module = getattr(obj, "__module__", None)
    return f"{module}.{name}" if module else None


def setup(app: Sphinx) -> dict:
    write_pages(Path(app.srcdir))
    app.connect("missing-reference", resolve_public_alias)
    importlib.import_module("formation_dfd")
    return {"parallel_read_safe": True, "parallel_write_safe": True, "version": "1"}


__all__ = ["resolve_public_alias", "setup", "write_pages"]
