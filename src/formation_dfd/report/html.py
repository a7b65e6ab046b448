"""report.html: the paper reproduced, in one self-contained file that opens offline.

One page: a table of contents, the side-by-side table (ours beside the paper's), the formation
animation (plain JavaScript on canvases, its data embedded as JSON), the figures (PNG embedded
as ``data:`` URIs, their SVG as a ``data:`` download), the decisions taken where the paper is
unclear (Markdown, with every "Eq. (N)" linked to the equation index) and that index.

Nothing is fetched at view time: no external ``src`` or ``href`` (only ``data:`` and ``#``),
the CSS and the script are inline. Every string the caller gives is escaped, except
``intro_html``, which is HTML by contract and is checked for external references; the
Markdown is rendered with raw HTML off, its links to other files kept as text.
"""

from __future__ import annotations

import base64
import re
from pathlib import Path
from typing import Any

from formation_dfd.plots.animation_page import animation_section, external_references, page
from formation_dfd.plots.animation_page import escape as _esc

__all__ = ["VERDICTS", "external_references", "render_report"]

VERDICTS = {
    # verdict: (mark shown before the word, CSS class); the mark and the word carry the
    # meaning, the colour only repeats it
    "matches": ("\u2713", "v-matches"),
    "better": ("\u25b2", "v-better"),
    "worse": ("\u25bc", "v-worse"),
    "paper gives none": ("\u2013", "v-none"),
    "differs": ("\u2260", "v-differs"),
    "not comparable": ("\u2298", "v-none"),
}
TABLE_KEYS = ("group", "quantity", "paper", "ours", "difference", "verdict", "note")
FIGURE_KEYS = ("id", "title", "caption", "png")
DECISION_KEYS = ("id", "title", "body_markdown", "source")
EQUATION_KEYS = ("number", "title", "where", "doc")
_ANCHOR = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_EQ_NUMBER = r"\(([A-Z]?\d+[a-z]?)\)"
_EQ_HEAD = re.compile(r"\b(Eqs?\.)(\s*)" + _EQ_NUMBER)
_EQ_NEXT = re.compile(r"(\s*(?:\u2013|\u2014|-|,|and|or|to|,\s*and)\s*)" + _EQ_NUMBER)


# --------------------------------------------------------------------------- checks
def _require(items: list[dict], keys: tuple[str, ...], what: str) -> None:
    """Every dict of ``items`` has ``keys``; a one-line error naming the first missing one."""
    if not isinstance(items, list):
        raise ValueError(f"{what}: expected a list of dicts, got {type(items).__name__}")
    for k, item in enumerate(items):
        if not isinstance(item, dict):
            raise ValueError(f"{what}[{k}]: expected a dict, got {type(item).__name__}")
        for key in keys:
            if key not in item:
                raise ValueError(f"{what}[{k}]: missing key {key!r} (needs {', '.join(keys)})")


def _anchor_id(value: Any, what: str) -> str:
    """``value`` as the tail of an anchor id, refused unless letters, digits, ``_.-``."""
    text = str(value)
    if not _ANCHOR.fullmatch(text):
        raise ValueError(f"{what}: {text!r} is not usable in an anchor (letters, digits, _ . -)")
    return text


# --------------------------------------------------------------------------- text


def _link_equations(escaped: str, known: set[str]) -> str:
    """``escaped`` (already HTML-escaped text) with "Eq. (N)", "Eqs. (N)–(M)" linked to #eq-N.

    Only numbers of the equation index are linked (a dangling link would send the reader
    nowhere); the others stay text.
    """

    def one(number: str, text: str) -> str:
        if number not in known:
            return text
        return f'<a class="eq-ref" href="#eq-{_esc(number)}">{text}</a>'

    out, pos = [], 0
    for head in _EQ_HEAD.finditer(escaped):
        if head.start() < pos:
            continue
        out.append(escaped[pos : head.start()])
        out.append(head.group(1) + head.group(2) + one(head.group(3), f"({head.group(3)})"))
        pos = head.end()
        while nxt := _EQ_NEXT.match(escaped, pos):
            out.append(nxt.group(1) + one(nxt.group(2), f"({nxt.group(2)})"))
            pos = nxt.end()
    out.append(escaped[pos:])
    return "".join(out)


def _text(value: Any, known: set[str]) -> str:
    """A caller's plain string, escaped, with its equation mentions linked."""
    return _link_equations(_esc(value), known)


def _markdown(body: str, known: set[str]) -> str:
    """Markdown rendered with raw HTML off; links out of the page kept as text, Eqs. linked."""
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False}).enable("table")

    def link_open(self, tokens, idx, options, env):
        href = tokens[idx].attrGet("href") or ""
        internal = href.startswith("#")
        env.setdefault("links", []).append(internal)
        if internal:
            return f'<a href="{_esc(href)}">'
        # A link to another file or site would leave the report; the reader sees where it
        # pointed, as text.
        return f'<span class="ref" title="{_esc(href)}">'

    def link_close(self, tokens, idx, options, env):
        return "</a>" if env["links"].pop() else "</span>"

    def image(self, tokens, idx, options, env):
        token = tokens[idx]
        src = token.attrGet("src") or ""
        alt = self.renderInlineAsText(token.children or [], options, env)
        if src.lower().startswith("data:image/"):
            return f'<img src="{_esc(src)}" alt="{_esc(alt)}">'
        return f'<span class="ref" title="{_esc(src)}">[image: {_esc(alt)}]</span>'

    def text(self, tokens, idx, options, env):
        escaped = _esc(tokens[idx].content)
        # No link inside a link: a mention in a link's text stays as it is.
        return escaped if any(env.get("links", [])) else _link_equations(escaped, known)

    md.add_render_rule("link_open", link_open)
    md.add_render_rule("link_close", link_close)
    md.add_render_rule("image", image)
    md.add_render_rule("text", text)
    return md.render(body, {})


def _png_data(path: Path) -> tuple[str, int, int]:
    """A PNG file as a data: URI, with its width and height in pixels (from its IHDR)."""
    data = Path(path).read_bytes()
    if not data.startswith(_PNG_SIGNATURE) or data[12:16] != b"IHDR":
        raise ValueError(f"figure {path}: not a PNG file")
    width = int.from_bytes(data[16:20], "big")
    height = int.from_bytes(data[20:24], "big")
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii"), width, height


# --------------------------------------------------------------------------- sections
def _toc(figures: list[dict], decisions: list[dict], has_equations: bool) -> str:
    def cols(items: list) -> str:
        # two columns where a list would otherwise run down a screen
        return ' class="cols"' if len(items) > 6 else ""

    fig_items = "".join(
        f'<li><a href="#fig-{_esc(f["id"])}">{_esc(f["title"])}</a></li>' for f in figures
    )
    dec_items = "".join(
        f'<li><a href="#dec-{_esc(d["id"])}">{_esc(d["id"])}: {_esc(d["title"])}</a></li>'
        for d in decisions
    )
    return (
        '<nav class="toc" aria-label="Contents"><h2 id="contents">Contents</h2><ol>'
        '<li><a href="#table">Side-by-side table</a></li>'
        '<li><a href="#animation">Animation of the formation</a></li>'
        f'<li><a href="#figures">Figures</a><ol{cols(figures)}>{fig_items}</ol></li>'
        f'<li><a href="#decisions">Decisions where the paper is unclear</a>'
        f"<ol{cols(decisions)}>{dec_items}</ol></li>"
        + ('<li><a href="#equations">Equation index</a></li>' if has_equations else "")
        + "</ol></nav>"
    )


def _table(rows: list[dict], known: set[str]) -> str:
    groups: dict[str, list[tuple[int, dict]]] = {}
    for k, row in enumerate(rows):
        verdict = str(row["verdict"])
        if verdict not in VERDICTS:
            raise ValueError(
                f"table[{k}]: verdict {verdict!r} is not one of {', '.join(map(repr, VERDICTS))}"
            )
        groups.setdefault(str(row["group"]), []).append((k, row))
    body = []
    for g, (group, members) in enumerate(groups.items()):
        lines = [
            f'<tbody class="group" id="table-group-{g}"><tr><th class="group-head" colspan="6" '
            f'scope="rowgroup">{_esc(group)}</th></tr>'
        ]
        for k, row in members:
            mark, css = VERDICTS[str(row["verdict"])]
            lines.append(
                f'<tr class="row" id="row-{k}"><th scope="row">{_text(row["quantity"], known)}'
                f'</th><td class="num">{_esc(row["paper"])}</td>'
                f'<td class="num">{_esc(row["ours"])}</td>'
                f'<td class="num">{_esc(row["difference"])}</td>'
                f'<td class="verdict {css}"><span aria-hidden="true">{mark}</span> '
                f"{_esc(row['verdict'])}</td>"
                f'<td class="note">{_text(row["note"], known)}</td></tr>'
            )
        lines.append("</tbody>")
        body.append("".join(lines))
    legend = " ".join(
        f'<span class="verdict {css}"><span aria-hidden="true">{mark}</span> {_esc(v)}</span>'
        for v, (mark, css) in VERDICTS.items()
    )
    return (
        '<section id="table"><h2>Side-by-side table: ours beside the paper\'s</h2>'
        f'<p class="legend-line">Verdicts: {legend}</p>'
        '<div class="table-wrap"><table class="compare"><thead><tr>'
        '<th scope="col">quantity</th><th scope="col">paper</th><th scope="col">ours</th>'
        '<th scope="col">difference</th><th scope="col">verdict</th><th scope="col">note</th>'
        f"</tr></thead>{''.join(body)}</table></div></section>"
    )


def _figures(figures: list[dict], known: set[str]) -> str:
    parts = ['<section id="figures"><h2>Figures</h2>']
    for f in figures:
        uri, width, height = _png_data(f["png"])
        fid = _esc(f["id"])
        extra = ""
        if f.get("svg"):
            svg = base64.b64encode(Path(f["svg"]).read_bytes()).decode("ascii")
            extra = (
                f'<p class="downloads"><a href="data:image/svg+xml;base64,{svg}" '
                f'download="{fid}.svg">Download as SVG</a></p>'
            )
        parts.append(
            f'<figure class="fig" id="fig-{fid}"><h3>{_esc(f["title"])}</h3>'
            f'<img src="{uri}" width="{width}" height="{height}" alt="{_esc(f["title"])}">'
            f"<figcaption>{_text(f['caption'], known)}</figcaption>{extra}</figure>"
        )
    parts.append("</section>")
    return "".join(parts)


def _decisions(decisions: list[dict], known: set[str]) -> str:
    parts = [
        '<section id="decisions"><h2>Decisions where the paper is unclear</h2>'
        "<p>Where the paper's text is damaged or silent we had to choose; each choice, as the "
        "project's documents give it.</p>"
    ]
    for d in decisions:
        parts.append(
            f'<article class="decision" id="dec-{_esc(d["id"])}">'
            f"<h3>{_esc(d['id'])}: {_esc(d['title'])}</h3>"
            f'<div class="md">{_markdown(str(d["body_markdown"]), known)}</div>'
            f'<p class="source">Source: <code>{_esc(d["source"])}</code></p></article>'
        )
    parts.append("</section>")
    return "".join(parts)


def _equations(equations: list[dict], known: set[str]) -> str:
    rows = "".join(
        f'<tr id="eq-{_esc(e["number"])}"><th scope="row">({_esc(e["number"])})</th>'
        f"<td>{_text(e['title'], known)}</td><td><code>{_esc(e['where'])}</code></td>"
        f'<td class="doc">{_text(e["doc"], known)}</td></tr>'
        for e in equations
    )
    return (
        '<section id="equations"><h2>Equation index</h2>'
        "<p>The paper's equations and where the code computes each.</p>"
        '<div class="table-wrap"><table class="equations"><thead><tr><th scope="col">Eq.</th>'
        '<th scope="col">what</th><th scope="col">where</th><th scope="col">notes</th></tr>'
        f"</thead><tbody>{rows}</tbody></table></div></section>"
    )


# --------------------------------------------------------------------------- page
def render_report(
    path: Path | str,
    *,
    title: str,
    intro_html: str,
    table: list[dict],
    figures: list[dict],
    decisions: list[dict],
    equations: list[dict],
    animation: dict,
    meta: dict,
) -> Path:
    """Write report.html: one self-contained page that opens offline (issue 9, item 4).

    Parameters
    ----------
    path : Path or str
        The file to write (replaced whole: written beside it, then renamed).
    title : str
        The page's title and heading (escaped).
    intro_html : str
        HTML under the heading, given as HTML (not escaped); refused if it references
        anything outside the page (see :func:`external_references`).
    table : list of dict
        Rows ``group, quantity, paper, ours, difference, verdict, note`` (strings),
        ``verdict`` one of :data:`VERDICTS`; shown grouped by ``group``, in the order given.
    figures : list of dict
        ``id`` (anchor ``#fig-<id>``), ``title``, ``caption``, ``png`` (Path, embedded) and
        optionally ``svg`` (Path, offered as a download).
    decisions : list of dict
        ``id`` (anchor ``#dec-<id>``), ``title``, ``body_markdown``, ``source``.
    equations : list of dict
        ``number`` (anchor ``#eq-<number>``), ``title``, ``where`` (module), ``doc``. Every
        "Eq. (N)" / "Eqs. (N)–(M)" in the decisions, notes and captions whose number is here
        links to its row.
    animation : dict
        :func:`formation_dfd.report.animation.animation_data`'s output.
    meta : dict of str to str
        Shown in the footer (version, date, command, wall times).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        A missing key, an unknown verdict, an id unusable in an anchor, a duplicate anchor, a
        figure that is not a PNG, or an ``intro_html`` with external references.
    """
    _require(table, TABLE_KEYS, "table")
    _require(figures, FIGURE_KEYS, "figures")
    _require(decisions, DECISION_KEYS, "decisions")
    _require(equations, EQUATION_KEYS, "equations")
    if not isinstance(animation, dict):
        raise ValueError("animation: expected animation_data(result)'s dict")
    if not isinstance(meta, dict):
        raise ValueError("meta: expected a dict of str to str")
    seen: set[str] = set()
    for what, items, key, prefix in (
        ("figures", figures, "id", "fig-"),
        ("decisions", decisions, "id", "dec-"),
        ("equations", equations, "number", "eq-"),
    ):
        for k, item in enumerate(items):
            anchor = prefix + _anchor_id(item[key], f"{what}[{k}].{key}")
            if anchor in seen:
                raise ValueError(f"{what}[{k}].{key}: {item[key]!r} is given twice")
            seen.add(anchor)
    outside = external_references(intro_html)
    if outside:
        raise ValueError(f"intro_html: references outside the page: {outside[0]!r}")
    known = {str(e["number"]) for e in equations}

    main = (
        f"{_toc(figures, decisions, bool(equations))}<main>"
        f"{_table(table, known)}{_animation(animation)}{_figures(figures, known)}"
        f"{_decisions(decisions, known)}"
        f"{_equations(equations, known) if equations else ''}</main>"
    )
    text = page(title, f'<div class="intro">{intro_html}</div>', main, meta)
    from formation_dfd.report.pipeline import write_atomically

    return write_atomically(Path(path), text)


def _animation(animation: dict) -> str:
    """The animation section, described as the paper's run."""
    n = int(animation.get("n_frames", 0))
    description = (
        f"<p>Scenario <code>{_esc(animation.get('scenario', ''))}</code>, "
        f"{n} frames at {_esc(animation.get('rate_hz', ''))} Hz of simulated time. Left: the "
        "whole run, paths faint and the part flown so far darker. Right: a close-up that "
        "follows the healthy vehicles, with the sensing links; a vehicle out of view is drawn "
        "at the edge with its distance. Space plays and pauses while the animation is on "
        "screen.</p>"
    )
    return animation_section(animation, description)
