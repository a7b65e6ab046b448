"""Results folders: written whole or not at all, and never over what this package did not write.

Every command that writes a folder (``run --out``, ``first-order --out``) stages it in a hidden
sibling and swaps it in only once complete, so an interrupted or failed write leaves the earlier
folder as it was. A folder that exists is replaced only if it is empty or holds an earlier output
of the same command (its hidden marker file says so): ``--out ~/data`` must never delete
someone's data.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from formation_dfd.errors import FormationDFDError


class OutputFolderError(FormationDFDError, ValueError):
    """The output folder cannot be written or replaced; the message says why and what to do."""


MARKER_NAME = ".formation-dfd.json"  # in every folder this package writes: who wrote it


def _written_by(path: Path) -> str | None:
    """The command recorded in ``path``'s marker file, or None if there is none."""
    try:
        return str(json.loads((path / MARKER_NAME).read_text(encoding="utf-8"))["written_by"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def check_replaceable(out: str | Path, marker: str, what: str) -> Path:
    """Check, before any work, that ``out`` may be (over)written; return it resolved.

    A folder that exists is replaced only if it is empty or its marker file
    (:data:`MARKER_NAME`) says ``what`` wrote it: a file of the right name alone (say a
    ``summary.json`` of someone else's) is not enough.

    Parameters
    ----------
    out : path
        The folder to write.
    marker : str
        The main file of this kind of output (e.g. ``summary.json``), named in messages.
    what : str
        What writes it (e.g. ``"formation-dfd run"``), recorded in and checked against the
        marker file.

    Raises
    ------
    OutputFolderError
        If ``out`` is a file, a non-empty folder another hand wrote, the current working folder
        (or holds it), or cannot be created.
    """
    path = Path(out).expanduser().resolve()
    if path.exists() and not path.is_dir():
        raise OutputFolderError(f"{out} is a file, not a folder; choose a folder name")
    if path.is_dir() and any(path.iterdir()) and _written_by(path) != what:
        raise OutputFolderError(
            f"{out} holds files that are not an earlier {what} output (it has no "
            f"{MARKER_NAME} of {what}, beside {marker}); choose a new or empty folder"
        )
    cwd = Path.cwd().resolve()
    if path == cwd or path in cwd.parents:
        raise OutputFolderError(
            f"{out} is the folder you are working in (or holds it); replacing it would leave "
            "your shell in a deleted folder: choose another folder"
        )
    ancestor = path.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir() or not os.access(ancestor, os.W_OK | os.X_OK):
        raise OutputFolderError(f"cannot create {out}: {ancestor} is not a writable folder")
    return path


@contextmanager
def staged_folder(out: str | Path, marker: str, what: str) -> Iterator[Path]:
    """Yield an empty staging folder; on normal exit it replaces ``out`` whole.

    On an exception the staging folder is removed and ``out`` is left untouched. The check of
    :func:`check_replaceable` is repeated here, in case the folder changed since.
    """
    path = check_replaceable(out, marker, what)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.tmp-", dir=path.parent))
    except OSError as exc:
        raise OutputFolderError(f"cannot create {out}: {exc.strerror or exc}") from None
    tmp.chmod(0o755)  # mkdtemp makes it private; a results folder is for sharing
    try:
        (tmp / MARKER_NAME).write_text(json.dumps({"written_by": what}) + "\n", encoding="utf-8")
        yield tmp
        _swap_in(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _swap_in(tmp: Path, out: Path) -> None:
    """Rename ``tmp`` to ``out``; an earlier ``out`` is moved aside first, removed after."""
    if not out.exists():
        os.replace(tmp, out)
        return
    old = out.with_name(f".{out.name}.old-{uuid.uuid4().hex[:8]}")
    os.replace(out, old)
    try:
        os.replace(tmp, out)
    except BaseException:
        os.replace(old, out)
        raise
    shutil.rmtree(old, ignore_errors=True)
