"""The paper end to end: :func:`reproduce_paper`, what ``formation-dfd paper`` calls.

It chains the stages of :mod:`formation_dfd.report.stages` through the cached
:class:`~formation_dfd.report.pipeline.Pipeline` into one folder::

    DIR/identification/   formation-dfd identify on the paper scenario
    DIR/design/           formation-dfd design (the detectors' observers, Prop. 1)
    DIR/first-order/      formation-dfd first-order (Fig. 3)
    DIR/experiment/       the paper run with that design: run/, figures/, checks.json
    DIR/figures/          the report's figures, PNG and SVG, with index.json
    DIR/table/            table.md and table.json: ours beside the paper's
    DIR/report/           report.html and its stamp
    DIR/report.html       the file to open (a copy of report/report.html)
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from formation_dfd.errors import CommandFailed
from formation_dfd.report import stages
from formation_dfd.report.pipeline import PAPER_WRITER, Pipeline, StageOutcome
from formation_dfd.results.folder import MARKER_NAME, check_replaceable, release

__all__ = ["reproduce_paper"]


def reproduce_paper(
    out: Path | str,
    *,
    force: bool = False,
    progress: Callable[[str], None] | None = None,
    verbose: bool = False,
    rules: bool = False,
) -> dict[str, StageOutcome]:
    """Reproduce the paper end to end into ``out``: run (or reuse) every stage of the chain.

    The stages (:func:`formation_dfd.report.stages.paper_stages`): identification (Eq. (1)),
    design (Prop. 1), first-order (Sec. III.A), experiment (Sec. IV), figures, table, report.

    Parameters
    ----------
    out : path
        DIR. Created if missing; an existing DIR must be empty or an earlier output of this
        command (its marker file says so): ``--out ~/data`` never overwrites someone's data.
    force : bool
        Redo every stage.
    progress : callable, optional
        Called with one line per stage start and end.
    verbose : bool
        Also pass the stages' own progress lines (the design's μ search, ...) to ``progress``.
    rules : bool
        Also compare the evaluation rules on the same runs (a ``rules`` stage: 620 runs, about
        5 min on two cores): their ROC and delays in the figures, the table and the report.

    Returns
    -------
    dict
        Stage name → :class:`StageOutcome`.

    Raises
    ------
    OutputFolderError
        ``out`` holds files this command did not write.
    CommandFailed
        A stage failed, or ``out`` could not be created (the stages done before are kept).

    Examples
    --------
    The whole chain takes about a minute (more while Numba compiles); a folder holding
    someone's files is refused before any stage runs:

    >>> import formation_dfd as fd
    >>> from pathlib import Path
    >>> outcomes = fd.reproduce_paper("paper-out")  # doctest: +SKIP
    >>> Path("data").mkdir()
    >>> _ = Path("data/mine.txt").write_text("keep me")
    >>> fd.reproduce_paper("data")
    Traceback (most recent call last):
    ...
    formation_dfd.results.folder.OutputFolderError: data holds files that are not ...
    """
    root = check_replaceable(out, "report.html", PAPER_WRITER)
    try:
        root.mkdir(parents=True, exist_ok=True)
        marker = root / MARKER_NAME
        if not marker.exists():
            marker.write_text(json.dumps({"written_by": PAPER_WRITER}) + "\n", encoding="utf-8")
    except OSError as exc:
        raise CommandFailed(f"cannot create {out}: {exc.strerror or exc}") from None
    try:
        pipeline = Pipeline(
            root,
            stages.paper_stages(rules=rules),
            force=force,
            progress=progress,
            settings={"verbose": verbose},
        )
        return pipeline.run()
    finally:
        release(root)
