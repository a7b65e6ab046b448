"""The stages of ``formation-dfd paper``: cached, each written whole or not at all.

A stage is a function of its inputs (plain JSON: settings, a scenario, the paper's values) and
of the stages it reads. Its folder ``DIR/<stage>/`` holds ``stamp.json``: the key of what made
it (SHA-256 over the stage's inputs, the keys of the stages it reads, the package's source
fingerprint and the versions of the libraries that compute it), the inputs themselves, the
wall time and a short record. A second run recomputes a stage only if that key changed, so
that editing one source file or one input redoes the stages that depend on it and nothing
else; ``force`` redoes all.

Every stage writes into a staging folder that replaces ``DIR/<stage>/`` only once complete
(:func:`formation_dfd.results.folder.staged_folder`, through the command that makes it, e.g.
``formation-dfd identify``'s writer): a stopped run leaves each stage either as it was or
whole. The stamp is written last, atomically, into the new folder: a folder without a valid
``stamp.json`` is never taken for a finished stage.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from formation_dfd.errors import CommandFailed, FormationDFDError

__all__ = [
    "PAPER_WRITER",
    "STAMP_NAME",
    "Pipeline",
    "Stage",
    "StageOutcome",
    "software_versions",
    "stage_key",
    "staged",
    "write_atomically",
]

PAPER_WRITER = "formation-dfd paper"
STAMP_NAME = "stamp.json"
STAMP_FORMAT = "formation-dfd paper stage 1"


class PipelineError(CommandFailed):
    """A stage could not finish; the message names the stage and why."""


def write_atomically(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary sibling and a rename: whole or not at all."""
    import os
    import tempfile

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text if text.endswith("\n") else text + "\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


@contextmanager
def staged(folder: Path) -> Iterator[Path]:
    """The staging folder of a stage written by this package's ``paper`` command itself."""
    from formation_dfd.results.folder import staged_folder

    with staged_folder(folder, STAMP_NAME, PAPER_WRITER) as tmp:
        yield tmp


REPORT_PACKAGE = "report"  # this package's own folder: it lays out, it computes nothing


def sources_fingerprint(*, report: bool, root: Path | None = None) -> str:
    """SHA-256 over the path and bytes of the package's ``*.py`` and data files.

    With ``report`` False the ``report`` package is left out: editing how the report is laid
    out does not redo the design or the experiment, while any edit of what computes them does.
    ``root``: the package folder (default: this package's).
    """
    import hashlib

    root = Path(__file__).resolve().parents[1] if root is None else Path(root)
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if not path.is_file() or "__pycache__" in rel.parts or path.suffix == ".pyc":
            continue
        if not report and rel.parts[0] == REPORT_PACKAGE:
            continue
        digest.update(rel.as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def software_versions(*, report: bool = False) -> dict[str, str]:
    """The versions that decide a stage's output: this package's sources and its numerics.

    The package's version string alone does not change with an edit in a checkout, so the
    SHA-256 of the source and data files (:func:`sources_fingerprint`) stands for it.
    """
    from formation_dfd.versions import library_versions, package_version

    return {
        "formation-dfd": package_version(),
        "sources": sources_fingerprint(report=report),
        **library_versions(),
    }


def stage_key(
    name: str, inputs: Mapping[str, Any], upstream: Mapping[str, str], software: Mapping[str, str]
) -> str:
    """SHA-256 (hex) of a stage's name, inputs, upstream keys and software, canonical JSON."""
    text = json.dumps(
        {"stage": name, "inputs": inputs, "upstream": dict(upstream), "software": dict(software)},
        sort_keys=True,
        separators=(",", ":"),
        allow_nan=True,  # a scenario holds inf (an unlimited sensing range): JSON's Infinity
    )
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Stage:
    """One step of the chain.

    Attributes
    ----------
    name : str
        Its folder under DIR (``design``) and its name in the progress lines.
    title : str
        What it does, for the progress line.
    reads : tuple of str
        The stages whose folders it reads (they run first; their keys enter its key).
    inputs : callable
        ``inputs(pipeline) -> dict``: the JSON-able inputs that, with ``reads``, determine its
        output.
    build : callable
        ``build(pipeline, folder) -> dict``: writes the stage's ``folder`` whole or not at all
        (a command's own staged writer, or :func:`staged`) and returns a short JSON-able
        record. The pipeline adds ``stamp.json`` after it returns: the replaced folder has
        none, so a stop in between leaves a stage that the next run redoes.
    layout : bool
        The stage lays out results (figures, table, report): the ``report`` package's
        sources enter its key; those of the computing stages leave it out.
    """

    name: str
    title: str
    reads: tuple[str, ...]
    inputs: Callable[[Pipeline], dict[str, Any]]
    build: Callable[[Pipeline, Path], dict[str, Any]]
    layout: bool = False


@dataclass(frozen=True)
class StageOutcome:
    """What a stage did in this run: ``cached`` (its folder was valid) or ``built``."""

    name: str
    status: str
    seconds: float
    key: str
    record: dict[str, Any]
    built_in_s: float  # the wall time of the run that built it (this one or an earlier one)


@dataclass
class Pipeline:
    """The stages of one output folder, run in order, each reused when its key still holds.

    Parameters
    ----------
    out : path
        DIR: the folder of the whole report, one subfolder per stage.
    stages : sequence of Stage
        In an order where each stage comes after those it reads.
    force : bool
        Rebuild every stage even if its folder is valid.
    progress : callable, optional
        Called with one line per stage start and end.
    """

    out: Path
    stages: Sequence[Stage]
    force: bool = False
    progress: Callable[[str], None] | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    outcomes: dict[str, StageOutcome] = field(default_factory=dict)
    _software: dict[bool, dict[str, str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.out = Path(self.out)
        seen: set[str] = set()
        for stage in self.stages:
            missing = [r for r in stage.reads if r not in seen]
            if missing:
                raise ValueError(f"stage {stage.name!r} reads {missing} before they run")
            seen.add(stage.name)

    def software(self, stage: Stage) -> dict[str, str]:
        """The software of a stage's key: the report package counts for layout stages only."""
        layout = stage.layout
        if layout not in self._software:
            self._software[layout] = software_versions(report=layout)
        return self._software[layout]

    def folder(self, name: str) -> Path:
        """The folder of stage ``name`` under DIR."""
        return self.out / name

    def _say(self, line: str) -> None:
        if self.progress is not None:
            self.progress(line)

    def key_of(self, stage: Stage) -> str:
        upstream = {r: self.outcomes[r].key for r in stage.reads}
        return stage_key(stage.name, stage.inputs(self), upstream, self.software(stage))

    def cached_stamp(self, stage: Stage, key: str) -> dict[str, Any] | None:
        """The stage's stamp if its folder is whole and was made by this key, else None."""
        try:
            stamp = json.loads((self.folder(stage.name) / STAMP_NAME).read_text("utf-8"))
        except (OSError, ValueError):
            return None
        if not isinstance(stamp, dict) or stamp.get("format") != STAMP_FORMAT:
            return None
        return stamp if stamp.get("key") == key else None

    def run(self) -> dict[str, StageOutcome]:
        """Run every stage (or reuse it); returns the outcomes by stage name."""
        n = len(self.stages)
        for k, stage in enumerate(self.stages, start=1):
            start = time.perf_counter()
            key = self.key_of(stage)
            stamp = None if self.force else self.cached_stamp(stage, key)
            tag = f"[{k}/{n}] {stage.name}"
            if stamp is not None:
                seconds = time.perf_counter() - start
                self.outcomes[stage.name] = StageOutcome(
                    stage.name, "cached", seconds, key, stamp["record"], stamp["wall_time_s"]
                )
                self._say(f"{tag}: up to date, reused ({seconds:.2f} s)")
                continue
            self._say(f"{tag}: {stage.title} ...")
            folder = self.folder(stage.name)
            try:
                record = stage.build(self, folder)
            except (FormationDFDError, KeyboardInterrupt):
                raise
            except Exception as exc:  # a stage's own failure, named, not a deep traceback
                raise PipelineError(
                    f"stage {stage.name} ({stage.title}) failed: {type(exc).__name__}: {exc} "
                    "(nothing of this stage was written; earlier stages are kept, so the same "
                    "command resumes here)"
                ) from exc
            seconds = time.perf_counter() - start
            stamp = {
                "format": STAMP_FORMAT,
                "stage": stage.name,
                "key": key,
                "inputs": stage.inputs(self),
                "upstream": {r: self.outcomes[r].key for r in stage.reads},
                "software": self.software(stage),
                "wall_time_s": seconds,
                "record": record,
            }
            write_atomically(folder / STAMP_NAME, json.dumps(stamp, indent=1, allow_nan=True))
            self.outcomes[stage.name] = StageOutcome(
                stage.name, "built", seconds, key, record, seconds
            )
            self._say(f"{tag}: done ({seconds:.1f} s)")
        return self.outcomes
