"""The formation animation as HTML: one section, its style and script, the page around it.

What the paper's report.html (:mod:`formation_dfd.report.html`) and a flight's report.html
(:mod:`formation_dfd.plots.flight_report`) share: :func:`animation_section` (the controls, the
whole-run view and the close-up on canvases, the selected watcher's residue rms against J_th,
the events) with its data embedded as JSON; :data:`STYLE` and :data:`SCRIPT` (plain CSS and
JavaScript, no library); :func:`page` (head, header, main, footer); and
:func:`external_references`, the check that nothing in a page is fetched from outside it.
"""

from __future__ import annotations

import html
import json
import re
from html.parser import HTMLParser
from typing import Any

__all__ = [
    "ANIMATION_KEYS",
    "SCRIPT",
    "STYLE",
    "animation_section",
    "escape",
    "external_references",
    "footer",
    "page",
    "script_json",
]

ANIMATION_KEYS = ("n_frames", "time", "vehicles", "x", "y", "state", "links", "watched")


class _RefCollector(HTMLParser):
    """Collects every ``src``/``href``/``srcset``/``xlink:href``/``action`` value and CSS url()."""

    ATTRS = frozenset({"src", "href", "srcset", "xlink:href", "action", "poster", "data"})

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.refs: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self._in_style = tag == "style"
        for name, value in attrs:
            if name in self.ATTRS and value is not None:
                self.refs.append(value.strip())
            if name == "style" and value:
                self.refs += _css_urls(value)

    handle_startendtag = handle_starttag

    def handle_endtag(self, tag: str) -> None:
        if tag == "style":
            self._in_style = False

    def handle_data(self, data: str) -> None:
        if self._in_style:
            self.refs += _css_urls(data)


def _css_urls(css: str) -> list[str]:
    """The targets of ``url(...)`` and ``@import "..."`` in CSS text."""
    found = re.findall(r"url\(\s*['\"]?([^'\")]*)", css)
    found += re.findall(r"@import\s+['\"]([^'\"]*)", css)
    return [f.strip() for f in found]


def external_references(text: str) -> list[str]:
    """Every reference in HTML ``text`` that would be fetched or followed outside the page.

    Anything in a ``src``, ``href``, ``srcset``, ``xlink:href``, ``action``, ``poster`` or
    ``data`` attribute, or a CSS ``url()``/``@import``, that is neither a ``data:`` URI nor an
    in-page ``#`` anchor.
    """
    parser = _RefCollector()
    parser.feed(text)
    parser.close()
    return [r for r in parser.refs if not (r.startswith("#") or r.lower().startswith("data:"))]


def escape(value: Any) -> str:
    """``str(value)`` escaped for HTML text and attribute values."""
    return html.escape(str(value), quote=True)


def script_json(obj: Any) -> str:
    """JSON for a ``<script type="application/json">``: nothing in it can end the element.

    ``<``, ``>`` and ``&`` are written as JSON escapes, so no ``</script>`` or ``<!--`` can
    appear, whatever a label holds; ``JSON.parse`` reads them back unchanged.
    """
    text = json.dumps(obj, ensure_ascii=False, separators=(",", ":"), allow_nan=False)
    for char, code in (("<", "\\u003c"), (">", "\\u003e"), ("&", "\\u0026")):
        text = text.replace(char, code)
    return text.replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


_LEGEND_ICONS = {
    # the same marks as the script draws on the canvases (drawVehicle)
    "nominal": "",
    "faulty": '<circle cx="13" cy="13" r="9.5" fill="none" stroke="#c00000" stroke-width="3"/>',
    "alarmed about by a healthy watcher": '<rect x="2" y="2" width="22" height="22" '
    'fill="none" stroke="#e07000" stroke-width="2" stroke-dasharray="4 2"/>',
    "detected (faulty and alarmed about)": '<circle cx="13" cy="13" r="9.5" fill="none" '
    'stroke="#c00000" stroke-width="3"/><rect x="2" y="2" width="22" height="22" fill="none" '
    'stroke="#e07000" stroke-width="2" stroke-dasharray="4 2"/>',
}


def _legend(states: dict[str, str] | None = None) -> str:
    """The views' legend: ``states`` (shown label -> label of :data:`_LEGEND_ICONS`, default
    all of them) and the two kinds of edge."""
    dot = '<circle cx="13" cy="13" r="6" fill="#88a" stroke="#222" stroke-width="1"/>'
    shown = {name: name for name in _LEGEND_ICONS} if states is None else states
    items = [
        f'<span class="item"><svg width="26" height="26" aria-hidden="true">'
        f"{_LEGEND_ICONS[icon]}{dot}</svg>{escape(name)}</span>"
        for name, icon in shown.items()
    ]
    items.append(
        '<span class="item"><svg width="40" height="14" aria-hidden="true"><line x1="2" y1="7" '
        'x2="30" y2="7" stroke="#333" stroke-width="1.6"/><path d="M38 7 L29 3 L29 11 Z" '
        'fill="#333"/></svg>senses and follows</span>'
    )
    items.append(
        '<span class="item"><svg width="40" height="14" aria-hidden="true"><line x1="2" y1="7" '
        'x2="30" y2="7" stroke="#666" stroke-width="1.6" stroke-dasharray="5 3"/>'
        '<path d="M38 7 L29 3 L29 11 Z" fill="#666"/></svg>watches only</span>'
    )
    return f'<div class="legend" id="anim-legend">{"".join(items)}</div>'


def _residue_legend() -> str:
    def line(colour: str, dash: str = "") -> str:
        dashed = f' stroke-dasharray="{dash}"' if dash else ""
        return (
            f'<svg width="30" height="10" aria-hidden="true"><line x1="1" y1="5" x2="29" y2="5" '
            f'stroke="{colour}" stroke-width="2"{dashed}/></svg>'
        )

    tri = (
        '<svg width="14" height="12" aria-hidden="true"><path d="M2 1 L12 1 L7 11 Z" '
        'fill="#e07000"/></svg>'
    )
    items = (
        (line("#0b5cad"), "rms of r<sub>x</sub>"),
        (line("#d55e00"), "rms of r<sub>y</sub>"),
        (line("#111", "7 4"), "threshold J<sub>th</sub>"),
        (line("#c00000", "2 3"), "fault time"),
        (line("#999"), "the slot starts watching another vehicle"),
        (tri, "this watcher's alarm"),
        (line("#2a7"), "now"),
    )
    spans = "".join(f'<span class="item">{icon}{text}</span>' for icon, text in items)
    return f'<div class="legend" id="anim-residue-legend">{spans}</div>'


def _events(animation: dict) -> str:
    rows = []
    for a in animation.get("alarms", []):
        rows.append(
            (
                a["time_s"],
                a["frame"],
                f"alarm: {a['watcher']} about {a['watched']} ({a['axis']} axis)",
                str(a["cause"]).replace("_", " "),
            )
        )
    for r in animation.get("recoveries", []):
        follows = ", ".join(str(j) for j in r["follows"]) or "none"
        rows.append(
            (
                r["time_s"],
                r["frame"],
                f"recovery: {r['vehicle']} drops {r['dropped']}, follows {follows}",
                str(r["outcome"]).replace("_", " "),
            )
        )
    for f in animation.get("faults", []):
        rows.append((f["time_s"], f["frame"], f"fault: vehicle {f['vehicle']}", str(f["kind"])))
    if not rows:
        return '<p class="events-none">No fault, alarm or recovery in this run.</p>'
    rows.sort(key=lambda r: (r[0], r[2]))
    last = animation["n_frames"] - 1
    body = "".join(
        f"<tr><td class='num'>{t:.2f} s</td><td>{escape(what)}</td><td>{escape(kind)}</td>"
        f'<td><button type="button" class="goto" data-frame="{min(int(k), last)}">show</button>'
        "</td></tr>"
        for t, k, what, kind in rows
    )
    return (
        f'<details class="events"><summary>Events: faults, alarms and recoveries ({len(rows)})'
        '</summary><table><thead><tr><th scope="col">time</th><th scope="col">event</th>'
        '<th scope="col">kind</th><th scope="col"></th></tr></thead>'
        f"<tbody>{body}</tbody></table></details>"
    )


def animation_section(
    animation: dict,
    description_html: str,
    map_caption: str = "Whole run (x right, y up, m)",
    states: dict[str, str] | None = None,
) -> str:
    """The ``#animation`` section: controls, the two views, legends, the residue panel, the
    events and ``animation`` embedded as JSON (read by :data:`SCRIPT`).

    ``animation`` is :func:`formation_dfd.report.animation.animation_data`'s dict or
    :func:`formation_dfd.plots.flight_report.flight_animation_data`'s; ``description_html``
    (HTML, the caller's) goes under the heading; ``map_caption`` (escaped) under the left view;
    ``states`` the vehicle states the legend shows (label -> the paper's label; default all).

    Raises
    ------
    ValueError
        If ``animation`` lacks one of :data:`ANIMATION_KEYS`.
    """
    missing = [k for k in ANIMATION_KEYS if k not in animation]
    if missing:
        raise ValueError(
            f"animation: missing key {missing[0]!r} (give formation_dfd.report.animation's "
            "animation_data(result))"
        )
    n = int(animation["n_frames"])
    speeds = "".join(
        f'<option value="{s}"{" selected" if s == 10 else ""}>{s}\u00d7</option>'
        for s in (1, 2, 5, 10, 20, 50)
    )
    return (
        '<section id="animation"><h2>Animation of the formation</h2>'
        f"{description_html}"
        '<div class="anim-controls" role="group" aria-label="animation controls">'
        '<button type="button" id="anim-play" aria-pressed="false">\u25b6 Play</button>'
        f'<input type="range" id="anim-slider" min="0" max="{n - 1}" step="1" value="0" '
        'aria-label="time line (frame)">'
        '<output id="anim-time" for="anim-slider">t = 0.0 s</output>'
        '<span class="break" aria-hidden="true"></span>'
        f'<label>speed <select id="anim-speed">{speeds}</select></label>'
        '<label>watcher <select id="anim-watcher"></select></label></div>'
        '<div class="anim-views">'
        '<figure class="anim-view"><canvas id="anim-map" role="img" aria-label="planar paths '
        'of the whole run"></canvas>'
        f"<figcaption>{escape(map_caption)}</figcaption></figure>"
        '<figure class="anim-view"><canvas id="anim-close" role="img" aria-label="close-up of '
        'the formation with its sensing links"></canvas><figcaption id="anim-close-caption">'
        "Close-up</figcaption></figure></div>"
        f"{_legend(states)}"
        '<p id="anim-status" aria-live="polite"></p>'
        '<h3 id="anim-residue-title">Residue rms of the selected watcher</h3>'
        '<canvas id="anim-residue" role="img" aria-label="residue rms of the selected '
        'watcher with its threshold"></canvas>'
        f"{_residue_legend()}"
        '<p id="anim-readout" class="readout"></p>'
        f"{_events(animation)}"
        '<script type="application/json" id="anim-data">'
        f"{script_json(animation)}</script></section>"
    )


def footer(meta: dict) -> str:
    """The page's footer: ``meta`` (str to str, escaped) as a definition list."""
    items = "".join(f"<dt>{escape(k)}</dt><dd>{escape(v)}</dd>" for k, v in meta.items())
    return f'<footer id="meta"><h2>About this report</h2><dl>{items}</dl></footer>'


def page(
    title: str,
    header_html: str,
    main_html: str,
    meta: dict,
    extra_css: str = "",
    extra_script: str = "",
    script: str | None = None,
) -> str:
    """A whole page: ``title`` (escaped) as title and heading, ``header_html`` under it, then
    ``main_html`` (both HTML, the caller's), the footer of ``meta``, :data:`STYLE` (and
    ``extra_css``) and ``script`` (:data:`SCRIPT`; then ``extra_script``, run once the
    animation is set up) inline."""
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{escape(title)}</title><style>{STYLE}{extra_css}</style></head><body>"
        f'<div class="page"><header><h1>{escape(title)}</h1>{header_html}</header>'
        f"{main_html}{footer(meta)}</div>"
        f"<script>{SCRIPT if script is None else script}{extra_script}</script></body></html>\n"
    )


STYLE = r"""
:root { --fg: #1d1d1f; --muted: #4a4a4f; --line: #d0d3d8; --soft: #f5f6f8; --accent: #1f4e99; }
* { box-sizing: border-box; }
body { margin: 0; color: var(--fg); background: #fff;
  font: 16px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; }
.page { max-width: 1200px; margin: 0 auto; padding: 1.5rem 1.25rem 3rem; }
h1 { font-size: 1.85rem; line-height: 1.25; margin: 0 0 .5rem; }
h2 { font-size: 1.4rem; margin: 2.5rem 0 .75rem; padding-bottom: .25rem;
  border-bottom: 1px solid var(--line); }
h3 { font-size: 1.1rem; margin: 1.4rem 0 .5rem; }
a { color: var(--accent); }
code, pre { font-family: ui-monospace, "DejaVu Sans Mono", Menlo, monospace; font-size: .9em; }
nav.toc { background: var(--soft); border: 1px solid var(--line); border-radius: 6px;
  padding: .25rem 1.25rem .75rem; margin: 1.25rem 0; }
nav.toc h2 { font-size: 1.1rem; margin: .5rem 0; border: 0; }
nav.toc ol { margin: .2rem 0; padding-left: 1.4rem; }
nav.toc ol.cols { columns: 2 22rem; font-size: .95rem; }
.table-wrap { overflow-x: auto; }
table { border-collapse: collapse; width: 100%; font-size: .95rem; }
th, td { border-bottom: 1px solid var(--line); padding: .35rem .55rem; text-align: left;
  vertical-align: top; }
thead th { background: #e9edf2; }
th.group-head { background: var(--soft); font-size: 1rem; padding-top: .7rem; }
tbody.group th[scope=row] { font-weight: 500; }
td.num { font-variant-numeric: tabular-nums; white-space: nowrap; }
td.note, td.doc { color: var(--muted); font-size: .92rem; }
.verdict { white-space: nowrap; font-weight: 600; border-radius: 4px; padding: .1rem .4rem; }
td.verdict { border-radius: 0; padding: .35rem .55rem; }
.v-matches { background: #dff1e1; color: #145a1e; }
.v-better { background: #dde9f8; color: #0b3f8a; }
.v-worse { background: #fbe0df; color: #9d1414; }
.v-none { background: #ececec; color: #3a3a3a; }
.v-differs { background: #fdf0c8; color: #6b4500; }
.legend-line { line-height: 2; }
figure.fig { margin: 1.25rem 0 2.25rem; }
figure.fig img { max-width: 100%; height: auto; border: 1px solid var(--line); display: block; }
figcaption { color: var(--muted); font-size: .95rem; margin-top: .35rem; }
.downloads { margin: .25rem 0 0; font-size: .9rem; }
.md pre { background: var(--soft); padding: .5rem .75rem; overflow-x: auto; }
.md table { width: auto; }
.decision .source { color: var(--muted); font-size: .9rem; }
span.ref { text-decoration: underline dotted; }
.anim-controls { display: flex; flex-wrap: wrap; align-items: center; gap: .5rem 1rem;
  padding: .5rem .75rem; background: var(--soft); border: 1px solid var(--line);
  border-radius: 6px; }
.anim-controls label { white-space: nowrap; }
.anim-controls .break { flex-basis: 100%; height: 0; }
#anim-play { min-width: 6.5em; font-size: 1rem; padding: .3rem .8rem; cursor: pointer; }
#anim-slider { flex: 1 1 280px; min-width: 180px; }
#anim-time { font-variant-numeric: tabular-nums; min-width: 10.5em; font-weight: 600; }
select { font-size: .95rem; padding: .15rem .25rem; max-width: 22rem; }
.anim-views { display: grid; grid-template-columns: repeat(auto-fit, minmax(340px, 1fr));
  gap: 1rem; margin-top: .75rem; }
.anim-view { margin: 0; }
.anim-view canvas, #anim-residue { width: 100%; display: block; border: 1px solid var(--line);
  background: #fff; }
.legend { display: flex; flex-wrap: wrap; align-items: center; gap: .25rem 1.25rem;
  font-size: .92rem; margin: .6rem 0 .25rem; }
.legend .item { display: inline-flex; align-items: center; gap: .35rem; }
#anim-status, .readout { font-variant-numeric: tabular-nums; margin: .3rem 0; min-height: 1.5em; }
#anim-residue-title { margin-top: .75rem; }
details.events { margin: .75rem 0; }
details.events table { width: auto; }
button.goto { font-size: .85rem; cursor: pointer; }
footer { margin-top: 3rem; border-top: 1px solid var(--line); padding-top: .5rem;
  color: var(--muted); font-size: .92rem; }
footer h2 { font-size: 1.1rem; border: 0; margin: .5rem 0; }
footer dl { display: grid; grid-template-columns: max-content 1fr; gap: .2rem 1rem; margin: 0; }
footer dt { font-weight: 600; }
footer dd { margin: 0; font-family: ui-monospace, "DejaVu Sans Mono", monospace;
  overflow-wrap: anywhere; }
"""

# The animation: plain JavaScript, no library. It reads the JSON of animation_data() from
# #anim-data and draws three canvases: the whole run, a close-up following the formation, and
# the selected watcher's residue rms (‖r‖_τ, Eqs. (8), (24)) with its threshold J_th.
SCRIPT = r"""
(function () {
  "use strict";
  var dataEl = document.getElementById("anim-data");
  if (!dataEl) { return; }
  var D = JSON.parse(dataEl.textContent);
  var N = D.n_frames, NV = D.vehicles.length;
  var $ = function (id) { return document.getElementById(id); };
  var slider = $("anim-slider"), playBtn = $("anim-play"), speedSel = $("anim-speed");
  var watcherSel = $("anim-watcher"), timeOut = $("anim-time"), statusEl = $("anim-status");
  var readout = $("anim-readout"), section = $("animation");
  var mapC = $("anim-map"), closeC = $("anim-close"), resC = $("anim-residue");
  var FAULTY = 1, ALARMED = 2;
  var RED = "#c00000", ORANGE = "#e07000";
  var cur = 0, playing = false, simT = 0, lastTs = null;

  // [[index, value], ...] change lists (animation_data) -> one value per index
  function expand(changes, n, initial) {
    var out = new Array(n), j = 0, value = initial;
    for (var k = 0; k < n; k++) {
      while (j < changes.length && changes[j][0] <= k) { value = changes[j][1]; j++; }
      out[k] = value;
    }
    return out;
  }
  var linksAt = expand(D.links, N, []), watchedAt = expand(D.watched, N, []);
  var R = D.residues || { time: [], slots: [], rate_hz: 1 };
  var NR = R.time.length;
  R.slots.forEach(function (s) {
    s.thr = expand(s.threshold, NR, null);
    s.target = expand(s.watched, NR, null);
  });
  function ok(v) { return v !== null && v !== undefined && isFinite(v); }
  function pos(k, v) {
    var x = D.x[k][v], y = D.y[k][v];
    return ok(x) && ok(y) ? [x, y] : null;
  }

  // ---- views: the whole run (fixed) and the close-up (follows the healthy vehicles)
  function healthyCentre(k) {
    var sx = 0, sy = 0, n = 0, v, p;
    for (var pass = 0; pass < 2 && n === 0; pass++) {
      for (v = 0; v < NV; v++) {
        p = pos(k, v);
        if (p && (pass === 1 || !(D.state[k][v] & FAULTY))) { sx += p[0]; sy += p[1]; n++; }
      }
    }
    return n ? [sx / n, sy / n] : [0, 0];
  }
  var centres = [], spreads = [], bx0 = Infinity, bx1 = -Infinity, by0 = Infinity;
  var by1 = -Infinity;
  (function () {
    for (var pass = 0; pass < 2 && !(bx1 >= bx0); pass++) {
      for (var k = 0; k < N; k++) {
        for (var v = 0; v < NV; v++) {
          var p = pos(k, v);
          if (!p || (pass === 0 && (D.state[k][v] & FAULTY))) { continue; }
          bx0 = Math.min(bx0, p[0]); bx1 = Math.max(bx1, p[0]);
          by0 = Math.min(by0, p[1]); by1 = Math.max(by1, p[1]);
        }
      }
    }
    if (!(bx1 >= bx0)) { bx0 = -1; bx1 = 1; by0 = -1; by1 = 1; }
    for (var k2 = 0; k2 < N; k2++) {
      var c = healthyCentre(k2), s = 0;
      for (var v2 = 0; v2 < NV; v2++) {
        var q = pos(k2, v2);
        if (q && !(D.state[k2][v2] & FAULTY)) {
          s = Math.max(s, Math.abs(q[0] - c[0]), Math.abs(q[1] - c[1]));
        }
      }
      centres.push(c); spreads.push(s);
    }
  })();
  var sortedSpreads = spreads.slice().sort(function (a, b) { return a - b; });
  // 95th percentile: a healthy vehicle that strays for a moment leaves the view rather than
  // shrinking everyone else
  var halfView = Math.max(3, 1.15 * sortedSpreads[Math.floor(0.95 * (N - 1))] + 1.5);

  function sizeCanvas(c, heightFor) {
    var dpr = window.devicePixelRatio || 1, w = c.clientWidth || 400, h = heightFor(w);
    c.style.height = h + "px";
    c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
    var ctx = c.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    c.cssW = w; c.cssH = h;
    return ctx;
  }
  var mapCtx, closeCtx, resCtx, mapT, resStatic = null;
  function viewHeight(w) { return Math.round(Math.min(w * 0.82, 500)); }
  function transform(c, cx, cy, halfW, halfH, pad) {
    var sx = (c.cssW - 2 * pad) / (2 * halfW), sy = (c.cssH - 2 * pad) / (2 * halfH);
    var s = Math.min(sx, sy);
    return {
      s: s, pad: pad, c: c,
      px: function (x) { return c.cssW / 2 + (x - cx) * s; },
      py: function (y) { return c.cssH / 2 - (y - cy) * s; }
    };
  }
  function layout() {
    mapCtx = sizeCanvas(mapC, viewHeight);
    closeCtx = sizeCanvas(closeC, viewHeight);
    resCtx = sizeCanvas(resC, function () { return 240; });
    var mx = Math.max((bx1 - bx0) / 2, 1) * 1.04 + 1, my = Math.max((by1 - by0) / 2, 1) * 1.04 + 1;
    mapT = transform(mapC, (bx0 + bx1) / 2, (by0 + by1) / 2, mx, my, 28);
    resStatic = null;
  }
  function closeTransform(k) {
    var c = centres[k];
    return transform(closeC, c[0], c[1], halfView, halfView, 22);
  }

  // ---- drawing helpers
  function clampToView(T, px, py, margin) {
    var x = Math.min(Math.max(px, margin), T.c.cssW - margin);
    var y = Math.min(Math.max(py, margin), T.c.cssH - margin);
    return [x, y, x !== px || y !== py];
  }
  function drawVehicle(ctx, px, py, r, colour, code) {
    if (code & ALARMED) {
      ctx.save(); ctx.setLineDash([4, 2]); ctx.strokeStyle = ORANGE; ctx.lineWidth = 2;
      var h = r + 6; ctx.strokeRect(px - h, py - h, 2 * h, 2 * h); ctx.restore();
    }
    if (code & FAULTY) {
      ctx.beginPath(); ctx.arc(px, py, r + 3.5, 0, 2 * Math.PI);
      ctx.strokeStyle = RED; ctx.lineWidth = 3; ctx.stroke();
    }
    ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI);
    ctx.fillStyle = colour; ctx.fill();
    ctx.strokeStyle = "#222"; ctx.lineWidth = 1; ctx.stroke();
  }
  function drawOffView(ctx, T, p, colour, code, text) {
    // a vehicle outside the view: a triangle at the edge pointing towards it, with its id
    // and how far it is from the view's centre
    var px = T.px(p[0]), py = T.py(p[1]), q = clampToView(T, px, py, 16);
    var a = Math.atan2(py - q[1], px - q[0]);
    ctx.save(); ctx.translate(q[0], q[1]); ctx.rotate(a);
    ctx.beginPath(); ctx.moveTo(9, 0); ctx.lineTo(-6, -7); ctx.lineTo(-6, 7); ctx.closePath();
    ctx.fillStyle = colour; ctx.fill(); ctx.lineWidth = (code & FAULTY) ? 2.5 : 1;
    ctx.strokeStyle = (code & FAULTY) ? RED : "#222"; ctx.stroke(); ctx.restore();
    ctx.font = "12px system-ui, sans-serif"; ctx.fillStyle = "#222";
    // the text beside the triangle, on the inner side: at a side edge, level with it; at the
    // top or bottom, under or over it
    var w = ctx.measureText(text).width, lx, ly, low = q[1] > T.c.cssH / 2;
    if (q[0] >= T.c.cssW - 17) { lx = q[0] - 14 - w; ly = q[1] + 4; }
    else if (q[0] <= 17) { lx = q[0] + 14; ly = q[1] + 4; }
    else {
      lx = Math.min(Math.max(q[0] - w / 2, 2), T.c.cssW - w - 2);
      ly = q[1] + (low ? -14 : 22);
    }
    var spot = freeSpot(lx, ly, w, 0, low ? -15 : 15);
    ctx.fillStyle = "rgba(255,255,255,0.85)"; ctx.fillRect(spot[0] - 2, spot[1] - 11, w + 4, 14);
    ctx.fillStyle = "#222"; ctx.fillText(text, spot[0], spot[1]);
  }
  // labels placed on the canvas being drawn, so that a new one steps aside from them
  var placed = [];
  function freeSpot(x, y, w, dx, dy) {
    if (Math.abs(dx) < 1 && Math.abs(dy) < 1) { dy = 15; }
    for (var tries = 0; tries < 12; tries++) {
      var hit = placed.some(function (r) {
        return x < r[0] + r[2] + 2 && r[0] < x + w + 2 && y - 13 < r[1] && r[1] - 13 < y;
      });
      if (!hit) { break; }
      x += dx; y += dy;
    }
    placed.push([x, y, w]);
    return [x, y];
  }
  function arrow(ctx, x0, y0, x1, y1, shrink0, shrink1, dashed) {
    var dx = x1 - x0, dy = y1 - y0, L = Math.hypot(dx, dy);
    if (L < shrink0 + shrink1 + 4) { return; }
    var ux = dx / L, uy = dy / L;
    var ax = x0 + ux * shrink0, ay = y0 + uy * shrink0;
    var bx = x1 - ux * shrink1, by = y1 - uy * shrink1;
    ctx.save();
    ctx.strokeStyle = dashed ? "#666" : "#333"; ctx.fillStyle = ctx.strokeStyle;
    ctx.lineWidth = 1.6;
    if (dashed) { ctx.setLineDash([5, 3]); }
    ctx.beginPath(); ctx.moveTo(ax, ay); ctx.lineTo(bx - ux * 7, by - uy * 7); ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath(); ctx.moveTo(bx, by);
    ctx.lineTo(bx - ux * 9 - uy * 4, by - uy * 9 + ux * 4);
    ctx.lineTo(bx - ux * 9 + uy * 4, by - uy * 9 - ux * 4);
    ctx.closePath(); ctx.fill(); ctx.restore();
  }
  function edgeKey(e) { return e[0] + ">" + e[1]; }
  function heading(k, v) {
    var a = pos(Math.max(k - 1, 0), v), b = pos(Math.min(k + 1, N - 1), v);
    if (!a || !b) { return null; }
    var dx = b[0] - a[0], dy = b[1] - a[1], L = Math.hypot(dx, dy);
    return L > 1e-3 ? [dx / L, dy / L] : null;
  }

  // ---- the two planar views
  function drawMap(k) {
    var ctx = mapCtx, T = mapT, v, j, p;
    placed = [];
    ctx.clearRect(0, 0, mapC.cssW, mapC.cssH);
    drawScale(ctx, T, mapC);
    for (v = 0; v < NV; v++) {
      ctx.strokeStyle = D.colours[v]; ctx.lineWidth = 1;
      for (var pass = 0; pass < 2; pass++) {
        ctx.globalAlpha = pass === 0 ? 0.18 : 0.75;
        ctx.beginPath();
        var started = false, last = pass === 0 ? N - 1 : k;
        for (j = 0; j <= last; j++) {
          p = pos(j, v);
          if (!p) { started = false; continue; }
          if (started) { ctx.lineTo(T.px(p[0]), T.py(p[1])); }
          else { ctx.moveTo(T.px(p[0]), T.py(p[1])); started = true; }
        }
        ctx.stroke();
      }
    }
    ctx.globalAlpha = 1;
    // the close-up's window
    var C = centres[k];
    ctx.save(); ctx.setLineDash([3, 3]); ctx.strokeStyle = "#777"; ctx.lineWidth = 1;
    var sClose = closeTransform(k).s, w = closeC.cssW / (2 * sClose);
    var h = closeC.cssH / (2 * sClose);
    ctx.strokeRect(T.px(C[0] - w), T.py(C[1] + h), 2 * w * T.s, 2 * h * T.s);
    ctx.restore();
    for (v = NV - 1; v >= 0; v--) {
      p = pos(k, v);
      if (!p) { continue; }
      var px = T.px(p[0]), py = T.py(p[1]), q = clampToView(T, px, py, 8);
      if (q[2]) {
        var d = Math.hypot(p[0] - C[0], p[1] - C[1]);
        drawOffView(ctx, T, p, D.colours[v], D.state[k][v], D.vehicles[v] + ": " +
          Math.round(d) + " m");
      } else {
        drawVehicle(ctx, px, py, 4, D.colours[v], D.state[k][v]);
      }
    }
  }
  function drawScale(ctx, T, c) {
    // a scale bar of a round length, bottom left
    var target = 0.25 * c.cssW / T.s, pow = Math.pow(10, Math.floor(Math.log10(target)));
    var len = [1, 2, 5, 10].map(function (m) { return m * pow; })
      .filter(function (m) { return m <= target; }).pop() || pow;
    var x0 = 12, y0 = c.cssH - 12;
    ctx.strokeStyle = "#333"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x0, y0 - 4); ctx.lineTo(x0, y0); ctx.lineTo(x0 + len * T.s, y0);
    ctx.lineTo(x0 + len * T.s, y0 - 4); ctx.stroke();
    ctx.fillStyle = "#333"; ctx.font = "12px system-ui, sans-serif";
    ctx.fillText(len + " m", x0 + 4, y0 - 6);
  }
  var drawnLinks = [];
  function drawClose(k) {
    var ctx = closeCtx, T = closeTransform(k), v, j, p, px, py;
    var R0 = 7;
    placed = [];
    ctx.clearRect(0, 0, closeC.cssW, closeC.cssH);
    drawScale(ctx, T, closeC);
    // trails: the last 20 s
    var back = Math.max(0, k - Math.round(20 * D.rate_hz));
    ctx.lineWidth = 2; ctx.globalAlpha = 0.35;
    for (v = 0; v < NV; v++) {
      ctx.strokeStyle = D.colours[v]; ctx.beginPath();
      var started = false;
      for (j = back; j <= k; j++) {
        p = pos(j, v);
        if (!p) { started = false; continue; }
        if (started) { ctx.lineTo(T.px(p[0]), T.py(p[1])); }
        else { ctx.moveTo(T.px(p[0]), T.py(p[1])); started = true; }
      }
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
    var screen = [];
    for (v = 0; v < NV; v++) {
      p = pos(k, v);
      if (!p) { screen.push(null); continue; }
      px = T.px(p[0]); py = T.py(p[1]);
      var q = clampToView(T, px, py, 16);
      screen.push({ x: q[0], y: q[1], off: q[2], p: p });
    }
    // links: solid where followed, dashed where only watched
    var links = linksAt[k], watched = watchedAt[k], sensed = {};
    links.forEach(function (e) { sensed[edgeKey(e)] = true; });
    drawnLinks = links.map(function (e) { return [e[0], e[1]]; });
    function drawEdge(e, dashed) {
      var a = screen[e[0] - 1], b = screen[e[1] - 1];
      if (!a || !b) { return; }
      // stop the head at the target's ring or square, not under it
      var ring = D.state[k][e[1] - 1] ? 7 : 2;
      arrow(ctx, a.x, a.y, b.x, b.y, a.off ? 10 : R0 + 2, b.off ? 11 : R0 + ring, dashed);
    }
    links.forEach(function (e) { drawEdge(e, false); });
    watched.forEach(function (e) { if (!sensed[edgeKey(e)]) { drawEdge(e, true); } });
    var C = centres[k], clusters = [];
    for (v = NV - 1; v >= 0; v--) {
      var s = screen[v];
      if (!s) { continue; }
      if (s.off) {
        var d = Math.hypot(s.p[0] - C[0], s.p[1] - C[1]);
        drawOffView(ctx, T, s.p, D.colours[v], D.state[k][v], D.vehicles[v] + ": " +
          Math.round(d) + " m away");
        continue;
      }
      drawVehicle(ctx, s.x, s.y, R0, D.colours[v], D.state[k][v]);
      // vehicles on top of each other (a faulty one drifting into its neighbour) share one
      // label, "5, 6", rather than two ids printed over each other
      var home = null;
      clusters.forEach(function (c) {
        if (!home && Math.hypot(c.x - s.x, c.y - s.y) < 2 * R0 + 3) { home = c; }
      });
      if (home) { home.ids.push(D.vehicles[v]); }
      else { clusters.push({ x: s.x, y: s.y, v: v, ids: [D.vehicles[v]] }); }
    }
    ctx.font = "bold 14px system-ui, sans-serif";
    clusters.forEach(function (c) {
      // the label on the vehicle's left, across its direction of travel, where the
      // string's neighbours (ahead and behind) are not
      var hd = heading(k, c.v), ox = 0, oy = -1;
      if (hd) { ox = -hd[1]; oy = -hd[0]; }
      var label = c.ids.sort(function (a, b) { return a - b; }).join(", ");
      var tw = ctx.measureText(label).width, dist = R0 + 13;
      var spot = freeSpot(c.x + ox * dist - tw / 2, c.y + oy * dist + 5, tw, ox * 15, oy * 15);
      ctx.lineWidth = 3; ctx.strokeStyle = "rgba(255,255,255,0.9)";
      ctx.strokeText(label, spot[0], spot[1]);
      ctx.fillStyle = "#111"; ctx.fillText(label, spot[0], spot[1]);
    });
    $("anim-close-caption").textContent = "Close-up, " + (2 * halfView).toFixed(0) +
      " m across, centred on the healthy vehicles; arrows point from a vehicle to the one " +
      "it senses";
  }

  // ---- the residue rms of the selected watcher
  var slotIndex = 0;
  function niceStep(span, n) {
    var raw = span / n, p = Math.pow(10, Math.floor(Math.log10(raw))), m = raw / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  }
  var PAD = { l: 64, r: 14, t: 26, b: 38 };
  function resGeometry() {
    var slot = R.slots[slotIndex], ymax = 0, tmax = 0, t;
    if (slot) {
      for (var k = 0; k < NR; k++) {
        if (ok(slot.thr[k])) { tmax = Math.max(tmax, slot.thr[k]); }
        if (ok(slot.rms_x[k])) { ymax = Math.max(ymax, slot.rms_x[k]); }
        if (ok(slot.rms_y[k])) { ymax = Math.max(ymax, slot.rms_y[k]); }
      }
    }
    // the threshold in the middle of the plot; a runaway's rms is clipped at four times it
    t = tmax > 0 ? Math.max(1.6 * tmax, Math.min(1.05 * ymax, 4 * tmax)) : (ymax || 1) * 1.05;
    var W = resC.cssW - PAD.l - PAD.r, H = resC.cssH - PAD.t - PAD.b;
    var T1 = D.duration_s || (NR ? R.time[NR - 1] : 1) || 1;
    return {
      slot: slot, ymax: t, clipped: ymax > t,
      X: function (x) { return PAD.l + x / T1 * W; },
      Y: function (y) { return PAD.t + H - Math.min(y, t) / t * H; },
      W: W, H: H, T1: T1
    };
  }
  function series(ctx, G, values, colour, width) {
    ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.beginPath();
    var started = false;
    for (var k = 0; k < NR; k++) {
      var v = values[k];
      if (!ok(v)) { started = false; continue; }
      var x = G.X(R.time[k]), y = G.Y(v);
      if (started) { ctx.lineTo(x, y); } else { ctx.moveTo(x, y); started = true; }
    }
    ctx.stroke();
  }
  function drawResidueStatic() {
    var off = document.createElement("canvas"), dpr = window.devicePixelRatio || 1;
    off.width = resC.width; off.height = resC.height;
    var ctx = off.getContext("2d"); ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    var G = resGeometry(), k, v;
    ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, resC.cssW, resC.cssH);
    ctx.font = "12px system-ui, sans-serif"; ctx.fillStyle = "#333"; ctx.strokeStyle = "#ddd";
    ctx.lineWidth = 1;
    var xs = niceStep(G.T1, 8), ys = niceStep(G.ymax, 4);
    ctx.textAlign = "center";
    for (v = 0; v <= G.T1 + 1e-9; v += xs) {
      ctx.beginPath(); ctx.moveTo(G.X(v), PAD.t); ctx.lineTo(G.X(v), PAD.t + G.H); ctx.stroke();
      ctx.fillText(String(Math.round(v * 1000) / 1000), G.X(v), PAD.t + G.H + 15);
    }
    ctx.fillText("time (s)", PAD.l + G.W / 2, resC.cssH - 4);
    ctx.textAlign = "right";
    for (v = 0; v <= G.ymax + 1e-12; v += ys) {
      ctx.beginPath(); ctx.moveTo(PAD.l, G.Y(v)); ctx.lineTo(PAD.l + G.W, G.Y(v)); ctx.stroke();
      ctx.fillText(v.toFixed(ys < 0.01 ? 3 : 2), PAD.l - 6, G.Y(v) + 4);
    }
    ctx.save(); ctx.translate(14, PAD.t + G.H / 2); ctx.rotate(-Math.PI / 2);
    ctx.textAlign = "center"; ctx.fillText("rms (m)", 0, 0); ctx.restore();
    ctx.strokeStyle = "#888"; ctx.strokeRect(PAD.l, PAD.t, G.W, G.H);
    ctx.textAlign = "left";
    if (!G.slot) {
      ctx.fillStyle = "#333";
      ctx.fillText("No detector in this run.", PAD.l + 10, PAD.t + 20);
      resStatic = off; return;
    }
    // faults: dotted red verticals
    (D.faults || []).forEach(function (f) {
      ctx.save(); ctx.setLineDash([2, 3]); ctx.strokeStyle = RED; ctx.lineWidth = 1.2;
      ctx.beginPath(); ctx.moveTo(G.X(f.time_s), PAD.t); ctx.lineTo(G.X(f.time_s), PAD.t + G.H);
      ctx.stroke(); ctx.restore();
    });
    // where the slot changes the vehicle it watches
    var s = G.slot, prev = null, labels = [];
    for (k = 0; k < NR; k++) {
      if (s.target[k] !== prev) {
        if (s.target[k] !== null) { labels.push([R.time[k], s.target[k]]); }
        if (k > 0) {
          ctx.strokeStyle = "#999"; ctx.beginPath(); ctx.moveTo(G.X(R.time[k]), PAD.t);
          ctx.lineTo(G.X(R.time[k]), PAD.t + G.H); ctx.stroke();
        }
        prev = s.target[k];
      }
    }
    ctx.fillStyle = "#444";
    labels.forEach(function (l, i) {
      var x = G.X(l[0]) + 4, next = i + 1 < labels.length ? G.X(labels[i + 1][0]) : Infinity;
      var text = "watching " + l[1];
      if (x + ctx.measureText(text).width < next - 2) { ctx.fillText(text, x, PAD.t - 8); }
    });
    series(ctx, G, s.rms_x, "#0b5cad", 1.4);
    series(ctx, G, s.rms_y, "#d55e00", 1.4);
    ctx.save(); ctx.setLineDash([7, 4]); series(ctx, G, s.thr, "#111", 1.6); ctx.restore();
    // this watcher's alarms
    (D.alarms || []).forEach(function (a) {
      if (a.watcher !== s.watcher) { return; }
      var x = G.X(a.time_s), y = PAD.t + 2;
      ctx.fillStyle = ORANGE; ctx.beginPath(); ctx.moveTo(x, y + 10); ctx.lineTo(x - 5, y);
      ctx.lineTo(x + 5, y); ctx.closePath(); ctx.fill();
    });
    if (G.clipped) {
      ctx.fillStyle = "#444";
      ctx.fillText("(clipped at " + G.ymax.toFixed(2) + " m)", PAD.l + 6, PAD.t + 14);
    }
    resStatic = off;
  }
  function drawResidue(k) {
    if (!resStatic) { drawResidueStatic(); }
    var ctx = resCtx;
    ctx.setTransform(1, 0, 0, 1, 0, 0); ctx.clearRect(0, 0, resC.width, resC.height);
    ctx.drawImage(resStatic, 0, 0);
    var dpr = window.devicePixelRatio || 1; ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    var G = resGeometry(), t = D.time[k], x = G.X(t);
    ctx.strokeStyle = "#2a7"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x, PAD.t); ctx.lineTo(x, PAD.t + G.H); ctx.stroke();
    var s = G.slot;
    if (!s) { readout.textContent = ""; return; }
    var i = Math.min(NR - 1, Math.max(0, Math.floor(t * R.rate_hz + 1e-6)));
    function f(v) { return ok(v) ? v.toFixed(4) + " m" : "none"; }
    readout.textContent = "At t = " + t.toFixed(1) + " s, vehicle " + s.watcher +
      (s.target[i] !== null ? " watching " + s.target[i] : " watching none") +
      ": rms x " + f(s.rms_x[i]) + ", rms y " + f(s.rms_y[i]) + ", threshold " + f(s.thr[i]);
  }

  // ---- the state line
  var firstAlarm = {};
  (D.alarms || []).forEach(function (a) {
    // as the state: an alarm raised by a faulty watcher colours nobody
    if (a.cause !== "faulty_watcher" && !(a.watched in firstAlarm)) { firstAlarm[a.watched] = a; }
  });
  function statusText(k) {
    var groups = { 1: [], 2: [], 3: [] };
    for (var v = 0; v < NV; v++) {
      var c = D.state[k][v];
      if (!c) { continue; }
      var id = D.vehicles[v], a = firstAlarm[id];
      groups[c].push(c & ALARMED && a ? id + " (by " + a.watcher + " at " +
        a.time_s.toFixed(2) + " s)" : String(id));
    }
    var parts = [];
    if (groups[3].length) { parts.push("detected: " + groups[3].join(", ")); }
    if (groups[1].length) { parts.push("faulty, not yet detected: " + groups[1].join(", ")); }
    if (groups[2].length) { parts.push("alarmed about (healthy): " + groups[2].join(", ")); }
    var last = null;
    (D.recoveries || []).forEach(function (r) { if (r.frame <= k) { last = r; } });
    if (last) {
      parts.push("last re-link: " + last.vehicle + " dropped " + last.dropped + " at " +
        last.time_s.toFixed(2) + " s" + (last.follows.length ? ", follows " +
        last.follows.join(", ") : " (" + last.outcome.replace(/_/g, " ") + ")"));
    }
    return parts.length ? parts.join(" \u00b7 ") : "all vehicles nominal";
  }

  // ---- frames and controls
  function draw() {
    drawMap(cur); drawClose(cur); drawResidue(cur);
    timeOut.textContent = "t = " + D.time[cur].toFixed(1) + " s of " +
      D.time[N - 1].toFixed(1) + " s";
    statusEl.textContent = statusText(cur);
  }
  function setFrame(k, fromClock) {
    k = Math.max(0, Math.min(N - 1, Math.round(Number(k)) || 0));
    cur = k;
    if (!fromClock) { simT = D.time[k]; }
    slider.value = String(k);
    draw();
    return cur;
  }
  function tick(ts) {
    if (!playing) { return; }
    if (lastTs === null) { lastTs = ts; }
    simT += (ts - lastTs) / 1000 * Number(speedSel.value);
    lastTs = ts;
    var k = Math.floor(simT * D.rate_hz + 1e-6);
    if (k >= N - 1) { setFrame(N - 1, true); pause(); return; }
    if (k !== cur) { setFrame(k, true); }
    window.requestAnimationFrame(tick);
  }
  function play() {
    if (playing) { return; }
    if (cur >= N - 1) { setFrame(0); }
    playing = true; lastTs = null; simT = D.time[cur];
    playBtn.textContent = "\u275a\u275a Pause"; playBtn.setAttribute("aria-pressed", "true");
    window.requestAnimationFrame(tick);
  }
  function pause() {
    playing = false;
    playBtn.textContent = "\u25b6 Play"; playBtn.setAttribute("aria-pressed", "false");
  }
  playBtn.addEventListener("click", function () { if (playing) { pause(); } else { play(); } });
  slider.addEventListener("input", function () { setFrame(slider.value); });
  R.slots.forEach(function (s, i) {
    var seen = [];
    s.watched.forEach(function (w) {
      if (w[1] !== null && seen.indexOf(w[1]) < 0) { seen.push(w[1]); }
    });
    var opt = document.createElement("option");
    opt.value = String(i);
    opt.textContent = "vehicle " + s.watcher + (s.slot ? " (slot " + (s.slot + 1) + ")" : "") +
      ", watching " + (seen.join(" then ") || "none");
    watcherSel.appendChild(opt);
  });
  if (!R.slots.length) {
    var none = document.createElement("option"); none.textContent = "no detectors";
    watcherSel.appendChild(none); watcherSel.disabled = true;
  } else {
    // first shown: the watcher of the first detection (Fig. 6 of the paper)
    var det = (D.alarms || []).filter(function (a) { return a.cause === "detection"; })[0];
    var found = false;
    R.slots.forEach(function (s, i) {
      if (det && !found && s.watcher === det.watcher) { slotIndex = i; found = true; }
    });
    watcherSel.value = String(slotIndex);
  }
  function titleText() {
    var s = R.slots[slotIndex];
    $("anim-residue-title").textContent = s ? "Residue rms of vehicle " + s.watcher +
      "\u2019s detector (\u2016r\u2016_\u03c4 of Eq. (24)), both axes, with its threshold" :
      "Residue rms: no detector in this run";
  }
  watcherSel.addEventListener("change", function () {
    slotIndex = Number(watcherSel.value) || 0;
    resStatic = null; titleText(); drawResidue(cur);
  });
  Array.prototype.forEach.call(document.querySelectorAll("button.goto"), function (b) {
    b.addEventListener("click", function () {
      pause(); setFrame(Number(b.getAttribute("data-frame")));
      section.scrollIntoView({ block: "start" });
    });
  });
  document.addEventListener("keydown", function (ev) {
    if (ev.key !== " " && ev.code !== "Space") { return; }
    var t = ev.target, tag = t && t.tagName;
    if (tag === "BUTTON" || tag === "SELECT" || tag === "TEXTAREA" || tag === "SUMMARY" ||
        tag === "A" || (tag === "INPUT" && t.type !== "range") || (t && t.isContentEditable)) {
      return;
    }
    var box = section.getBoundingClientRect();
    if (box.bottom < 0 || box.top > window.innerHeight) { return; }
    ev.preventDefault();
    if (playing) { pause(); } else { play(); }
  });
  var resizeTimer = null;
  window.addEventListener("resize", function () {
    window.clearTimeout(resizeTimer);
    resizeTimer = window.setTimeout(function () { layout(); draw(); }, 100);
  });
  layout(); titleText(); setFrame(0);

  window.formationReport = {
    nFrames: N,
    frame: function () { return cur; },
    setFrame: function (k) { pause(); return setFrame(k); },
    play: play,
    pause: pause,
    playing: function () { return playing; },
    time: function () { return D.time[cur]; },
    links: function () { return drawnLinks.map(function (e) { return e.slice(); }); },
    state: function (id) { return D.state_names[D.state[cur][D.vehicles.indexOf(id)]]; },
    watcher: function () { var s = R.slots[slotIndex]; return s ? s.watcher : null; },
    vehiclePosition: function (id, view) {
      var v = D.vehicles.indexOf(id), p = v >= 0 ? pos(cur, v) : null;
      if (!p) { return null; }
      var T = view === "close" ? closeTransform(cur) : mapT;
      return [T.px(p[0]), T.py(p[1])];
    }
  };
})();
"""
