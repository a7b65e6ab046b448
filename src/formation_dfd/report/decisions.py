"""The decisions we took where the paper is unclear, read from the docs for the report.

The docs are where each decision is argued (``docs/*.md``); the report quotes them rather
than keep a second copy. A decision is a paragraph or list item that opens with a bold label:
``**S2: title.**``, ``**D1 — title.**``, ``* **D3 — title.**``, ``**Decision I1 — title.**``
or ``**Title (decision M1).**``; its body runs to the next blank line, heading or item.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path
from typing import Any

__all__ = ["DOC_FILES", "DocsMissing", "decision_sources", "docs_folder", "read_decisions"]

# The docs, in the order of the chain (model, identification, design, detectability, detectors).
DOC_FILES = ("model.md", "identification.md", "design.md", "detectability.md", "detection.md")

_ID = r"[A-Z]{1,2}\d{1,2}"
_SEP = r"\s*(?:—|–|:|-)\s*"
# The forms a decision's label takes in the docs, tried in order on a block's text.
_OPENINGS = (
    # **S2: title.**  /  **D1 — title.**  /  **Decision I1 — title.**  (at the block's start)
    re.compile(
        rf"^\s*(?:[*-]\s+|\d+\.\s+)?\*\*(?:Decision\s+)?(?P<id>{_ID}){_SEP}(?P<title>.+?)\*\*",
        re.S,
    ),
    # **Title (decision M1).**  /  **Conditioning (S5).**  (at the block's start)
    re.compile(
        rf"^\s*(?:[*-]\s+|\d+\.\s+)?\*\*(?P<title>[^*]+?)\s*\((?:decision\s+)?(?P<id>{_ID})\b[^)]*\)\.?\*\*",
        re.S,
    ),
    # **title** (decision M5)  /  (decision M2): **title**  (anywhere in the block)
    re.compile(rf"\*\*(?P<title>[^*]+?)\*\*\s*\(decision\s+(?P<id>{_ID})\)", re.S),
    re.compile(rf"\(decision\s+(?P<id>{_ID})\)[:.]?\s*\*\*(?P<title>[^*]+?)\*\*", re.S),
)
_HEADING_ID = re.compile(rf"\(decision\s+(?P<id>{_ID})(?::\s*(?P<title>.+))?\)\s*$")
_ITEM = re.compile(r"^(?:[*-]|\d+\.)\s")


class DocsMissing(FileNotFoundError):
    """The docs folder is not beside the installed package (an install without a checkout)."""


def docs_folder() -> Path:
    """The folder of the doc pages the report quotes.

    A wheel carries them in ``formation_dfd/report/docs/`` (``setup.py`` copies them there);
    a checkout has them in the repository's ``docs/`` (src layout: three levels above this
    file).

    Raises
    ------
    DocsMissing
        Neither holds every one of :data:`DOC_FILES`.
    """
    here = Path(__file__).resolve()
    places = (here.parent / "docs", here.parents[3] / "docs")
    for docs in places:
        if all((docs / name).is_file() for name in DOC_FILES):
            return docs
    raise DocsMissing(
        f"the docs ({', '.join(DOC_FILES)}) are neither at {places[0]} nor at {places[1]}: "
        "install the package from its wheel or from a checkout of the repository to quote "
        "its decisions"
    )


def decision_sources() -> dict[str, str]:
    """SHA-256 of each doc file (the report's inputs: an edited decision rebuilds it)."""
    try:
        docs = docs_folder()
    except DocsMissing:
        return {}
    return {name: hashlib.sha256((docs / name).read_bytes()).hexdigest() for name in DOC_FILES}


def _blocks(text: str) -> list[tuple[str, str]]:
    """The doc as (kind, text) blocks: ``heading``, ``item`` (a top-level list item) or
    ``para`` (a paragraph or an indented code block), in order."""
    out: list[tuple[str, str]] = []
    current: list[str] = []
    kind = "para"

    def flush() -> None:
        if current:
            out.append((kind, "\n".join(current)))
            current.clear()

    for line in text.splitlines():
        if line.startswith("#"):
            flush()
            out.append(("heading", line.lstrip("#").strip()))
            kind = "para"
        elif not line.strip():
            flush()
            kind = "para"
        elif _ITEM.match(line):
            flush()
            current.append(line)
            kind = "item"
        else:
            current.append(line)
    flush()
    return out


def _opening(block: str) -> tuple[str, str, re.Match | None, int] | None:
    """(label, title, the match to cut from the body or None, rank: 0 = an explicit label)."""
    for rank, pattern in enumerate(_OPENINGS):
        m = pattern.search(block)
        if m is not None:
            title = " ".join(m.group("title").split()).rstrip(".").strip()
            return m.group("id"), title, m if rank < 2 else None, rank
    return None


def read_decisions(docs: Path | None = None) -> list[dict[str, Any]]:
    """Every labelled decision of the docs, in order.

    A decision opened by a paragraph runs on through the paragraphs and code blocks after it
    until the next labelled block, heading or list; one opened by a list item is that item;
    one named in a heading (``(decision S0: ...)``) is the section's text up to its first
    labelled block.

    Returns
    -------
    list of dict
        ``id`` (``"design-S2"``: the doc's stem and the label, labels repeat across docs),
        ``title``, ``body_markdown`` (the text, the opening label removed), ``source``
        (``docs/design.md``) and ``section`` (the heading it sits under).
    """
    docs = docs_folder() if docs is None else Path(docs)
    out: list[dict[str, Any]] = []
    for name in DOC_FILES:
        stem = name.removesuffix(".md")
        blocks = _blocks((docs / name).read_text(encoding="utf-8"))
        found: dict[str, list[tuple[int, int, dict[str, Any]]]] = {}
        section = ""
        k = 0
        while k < len(blocks):
            kind, text = blocks[k]
            k += 1
            if kind == "heading":
                section = text
                m = _HEADING_ID.search(text)
                if m is None:
                    continue
                label, title, rank = m.group("id"), (m.group("title") or text).strip(), 0
                body = []
            else:
                opening = _opening(text)
                if opening is None:
                    continue
                label, title, start, rank = opening
                body = [text[start.end() :].strip() if start is not None else text]
                if kind == "item":
                    body = [" ".join(line.strip() for line in body[0].splitlines())]
            if kind != "item":
                while k < len(blocks) and blocks[k][0] == "para" and _opening(blocks[k][1]) is None:
                    body.append(blocks[k][1])
                    k += 1
            key = f"{stem}-{label}"
            entry = {
                "id": key,
                "title": title,
                "body_markdown": "\n\n".join(b for b in body if b).strip(),
                "source": f"docs/{name}",
                "section": section,
            }
            found.setdefault(key, []).append((rank, k, entry))
        # in the order of each decision's own (explicit) occurrence
        merged = [_merged(o) for o in found.values()]
        out.extend(entry for _, entry in sorted(merged, key=lambda m: m[0]))
    return out


POINTER_CHARS = 80  # an explicit label whose body is shorter only points elsewhere ("§1.3")


def _merged(occurrences: list[tuple[int, int, dict[str, Any]]]) -> tuple[int, dict[str, Any]]:
    """One decision from its occurrences in a doc.

    The explicit label ("**D3 — ...**") is the decision, a parenthetical "(D3)" elsewhere a
    part of it: when the explicit body only points there, the parts' text is appended.
    Among equals the first occurrence wins.
    """
    ranked = sorted(occurrences, key=lambda o: (o[0], o[1]))
    entry = dict(ranked[0][2])
    entry["body_markdown"] = entry["body_markdown"].lstrip(":;,. ")
    if len(entry["body_markdown"]) < POINTER_CHARS:
        parts = [o[2] for o in sorted(ranked[1:], key=lambda o: o[1])]
        entry["body_markdown"] = "\n\n".join(
            [entry["body_markdown"]] + [f"**{p['title']}.** {p['body_markdown']}" for p in parts]
        )
    return ranked[0][1], entry
