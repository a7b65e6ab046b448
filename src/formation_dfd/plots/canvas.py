"""One Matplotlib figure on the Agg canvas, without pyplot state: what the plot modules draw on.

Laying a figure out (constrained layout: every axes' ticks, tick labels and texts measured,
twice) costs about as much as rendering it, and ``savefig`` does it in a pass of its own over
the figure, drawing nothing, before the pass that renders. Here a figure is laid out once:

* :func:`save_png` lays it out at the resolution it saves it at, then renders it in one pass
  (the same pixels as ``savefig``);
* a figure whose labels are placed by measuring it (:func:`laid_out`, then
  :func:`keep_layout`) keeps the layout they were placed on when none of them reaches past
  its axes' frame: saving it only renders it;
* a grid of panels can do without a layout engine: :func:`lay_out_panels` places it from the
  size of its texts, each measured once; and every figure draws fewer ticks
  (:func:`few_ticks`), each a handful of artists measured and drawn.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.axis import Axis
    from matplotlib.backend_bases import RendererBase
    from matplotlib.figure import Figure
    from matplotlib.legend import Legend
    from matplotlib.transforms import Bbox

__all__ = [
    "PNG_COMPRESS_LEVEL",
    "RESULTS_DPI",
    "TICKS_PER_AXIS",
    "VEHICLE_COLOURS",
    "few_ticks",
    "keep_layout",
    "laid_out",
    "lay_out_panels",
    "legend_inside",
    "new_figure",
    "save_png",
    "time_labels_on_bottom_row",
]

# The figures of a results folder are saved at this resolution (SimulationResult.plot); those
# measured to place their labels are drawn at it, so that they are measured as they are saved.
RESULTS_DPI = 110

# zlib's level for the PNG files (Pillow's default, and savefig's, is 6): the same pixels,
# files 3 % larger, written in two thirds of the time (0.3 s less for a results folder's eight
# figures, benchmarks/run_out.py); levels 1 and 2 are no faster, the row filters dominate.
PNG_COMPRESS_LEVEL = 3

# At most this many major ticks on a linear axis of a results folder's figures (few_ticks):
# Matplotlib's automatic choice puts 7 to 9 on a panel 6 inches wide. Each tick is a Python
# object of five artists whose label the layout measures (twice) and the renderer draws again;
# with at most six, the nine figures of the paper run cost about a fifth less to draw and save
# (benchmarks/run_out.py), a time axis of 300 s reads every 100 s and a residue's axis up to
# 2 m every 0.5 m (five would leave it 0, 1, 2: too coarse to read a threshold against).
TICKS_PER_AXIS = 6


# Tol's muted scheme, ordered so that neighbours in a string (the vehicles a watcher sees
# together) differ in hue and lightness, and the palest (cyan, sand) go to the tail of the
# paper's string, which only vehicle 9 watches (8) or nobody (9).
VEHICLE_COLOURS = (
    "#332288",  # indigo
    "#CC6677",  # rose
    "#117733",  # green
    "#44AA99",  # teal
    "#AA4499",  # purple
    "#882255",  # wine
    "#999933",  # olive
    "#88CCEE",  # cyan
    "#DDCC77",  # sand
)


def new_figure(width: float, height: float, dpi: float | None = None) -> Figure:
    """A constrained-layout figure of ``width`` x ``height`` inches on its own Agg canvas
    (``dpi``: Matplotlib's default, 100, if not given)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained", dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def few_ticks(fig: Figure, ticks: int = TICKS_PER_AXIS) -> Figure:
    """At most ``ticks`` major ticks on each linear axis of ``fig`` whose ticks Matplotlib
    chooses (an ``AutoLocator``; fixed, log and date locators are left alone), at the same
    round steps (1, 2, 2.5, 5 and their decades); returns ``fig``.

    Examples
    --------
    >>> fig = new_figure(6.0, 2.0)
    >>> ax = fig.subplots()
    >>> _ = ax.plot([0.0, 300.0], [0.0, 1.0])
    >>> locator = few_ticks(fig).axes[0].xaxis.get_major_locator()
    >>> locator.tick_values(0.0, 300.0).tolist()
    [0.0, 100.0, 200.0, 300.0]
    """
    from matplotlib.ticker import AutoLocator, MaxNLocator

    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            # AutoLocator is a MaxNLocator subclass: only its exact type is Matplotlib's default.
            if type(axis.get_major_locator()) is AutoLocator:
                axis.set_major_locator(MaxNLocator(nbins=ticks - 1, steps=[1, 2, 2.5, 5, 10]))
    return fig


def time_labels_on_bottom_row(axes: Iterable[Axes]) -> None:
    """Keep the x tick labels and x label of a grid of panels on one time axis only on the
    bottom panel of each column (of the panels shown): the others share its time range, and
    their labels would only be measured and drawn again.

    Examples
    --------
    >>> fig = new_figure(6.0, 4.0)
    >>> top, bottom = fig.subplots(2, 1, sharex=True)
    >>> _ = [ax.set_xlabel("t (s)") for ax in (top, bottom)]
    >>> time_labels_on_bottom_row([top, bottom])
    >>> top.get_xlabel(), bottom.get_xlabel()
    ('', 't (s)')
    """
    shown = [ax for ax in axes if ax.get_visible()]
    lowest: dict[tuple[int, int], int] = {}
    for ax in shown:
        spec = ax.get_subplotspec()
        if spec is None:
            continue
        column = (id(spec.get_gridspec()), spec.colspan.start)
        lowest[column] = max(lowest.get(column, -1), spec.rowspan.stop)
    for ax in shown:
        spec = ax.get_subplotspec()
        if spec is None:
            continue
        if spec.rowspan.stop < lowest[(id(spec.get_gridspec()), spec.colspan.start)]:
            ax.tick_params(labelbottom=False)
            ax.set_xlabel("")


# Space (points) the panel layout leaves around what it measures: Matplotlib's constrained
# layout pads (figure.constrained_layout.h_pad and w_pad, 3 points) plus as much again, so that
# labels of neighbouring panels are never closer than about a label's gap.
PANEL_PAD_PT = 6.0


def lay_out_panels(fig: Figure, axes: Sequence[Axes], below: Artist | None = None) -> None:
    """Place a grid of panels from the size of their texts, without a layout engine.

    ``axes``: the panels, all on one GridSpec (hidden ones are skipped); ``below``: a figure
    legend to keep under them (put at the figure's lower centre), if any. The margins and the
    gaps between panels are made just wide enough for what each panel shows beside its frame:
    its y tick labels (each label measured once, at the figure's dpi) and y label to the left,
    its x tick labels and x label below, the end tick labels' overhangs, and whatever of its
    titles (with their pads), texts and legend lies outside the frame (a legend beside the
    axes; artists left out of the layout, as :func:`legend_inside` leaves a legend inside its
    axes, are not measured). The figure's suptitle, if any, goes at the top. A figure with
    other axes (a colour bar) or subfigures is left to its layout engine.

    A layout engine (constrained layout) measures every tick label of every panel in each of
    its two passes and again for each axis label's place: for a grid of eight panels, nearly a
    third of what the figure costs (benchmarks/run_out.py). Here the tick labels must be final
    (a locator that does not depend on the panel's size, as :func:`few_ticks` sets).

    Examples
    --------
    >>> fig = new_figure(6.0, 4.0)
    >>> axes = list(fig.subplots(2, 1).flat)
    >>> _ = [ax.set_ylabel("y (m)") for ax in axes]
    >>> lay_out_panels(few_ticks(fig), axes)
    >>> fig.get_layout_engine() is None
    True
    """
    import matplotlib

    rc = matplotlib.rcParams
    renderer = fig.canvas.get_renderer()
    to_pt = 72.0 / fig.dpi

    def tick_boxes(axis: Axis, limits: tuple[float, float]) -> list[Bbox]:
        low, high = sorted(limits)
        ticks = zip(axis.get_majorticklocs(), axis.get_majorticklabels(), strict=False)
        return [
            label.get_window_extent(renderer)
            for t, label in ticks
            if low <= t <= high and label.get_text()
        ]

    def drawn_box(artist: Artist) -> Bbox | None:
        """Its extent in pixels, None if it draws nothing (hidden, or a text without any)."""
        if not artist.get_visible() or getattr(artist, "get_text", lambda: "-")() == "":
            return None
        return artist.get_window_extent(renderer)

    def size_pt(artist: Artist) -> tuple[float, float]:
        box = drawn_box(artist)
        return (0.0, 0.0) if box is None else (box.width * to_pt, box.height * to_pt)

    shown = [ax for ax in axes if ax.get_visible()]
    if not shown or any(ax.get_visible() and ax not in shown for ax in fig.axes) or fig.subfigs:
        return  # nothing, or a colour bar or subfigure, to place: the layout engine stays
    grid = shown[0].get_subplotspec().get_gridspec()
    nrows, ncols = grid.get_geometry()
    left = [0.0] * ncols
    right = [0.0] * ncols
    top = [0.0] * nrows
    bottom = [0.0] * nrows
    for ax in shown:
        spec = ax.get_subplotspec()
        row, col = spec.rowspan.start, spec.colspan.start
        frame = ax.bbox
        if ax.yaxis.get_tick_params().get("labelleft", True):
            boxes = tick_boxes(ax.yaxis, ax.get_ylim())
            widest = max((b.width * to_pt for b in boxes), default=0.0)
            need = rc["ytick.major.size"] + rc["ytick.major.pad"] + widest
            left[col] = max(left[col], need + rc["axes.labelpad"] + size_pt(ax.yaxis.label)[0])
            # The end labels, centred on the frame's edges, reach half their height past them.
            top[row] = max([top[row], *((b.y1 - frame.y1) * to_pt for b in boxes)])
            bottom[row] = max([bottom[row], *((frame.y0 - b.y0) * to_pt for b in boxes)])
        x_params = ax.xaxis.get_tick_params()
        if x_params.get("labelbottom", True):
            boxes = tick_boxes(ax.xaxis, ax.get_xlim())
            tallest = max((b.height * to_pt for b in boxes), default=0.0)
            need = rc["xtick.major.size"] + rc["xtick.major.pad"] + tallest
            if ax.get_xlabel():
                need += rc["axes.labelpad"] + size_pt(ax.xaxis.label)[1]
            bottom[row] = max(bottom[row], need)
            right[col] = max([right[col], *((b.x1 - frame.x1) * to_pt for b in boxes)])
            left[col] = max([left[col], *((frame.x0 - b.x0) * to_pt for b in boxes)])
        # Titles (with their pads), texts placed in axes fractions and a legend anchored to
        # the axes (beside them, say): what of them reaches past the frame.
        legend = ax.get_legend()
        outside = [ax.title, ax._left_title, ax._right_title, *ax.texts]
        if legend is not None:
            outside.append(legend)
        if not x_params.get("labeltop", False) and ax.xaxis.get_label_position() == "bottom":
            # Nothing of the axes above its frame: its titles stay where they were measured,
            # at their pads above it, and drawing skips looking for what they should clear
            # (Matplotlib measures the x axis for it, making a minor tick: a tenth of a grid
            # figure's cost). set_title(y=...) sets the same flag.
            ax._autotitlepos = False
        for artist in outside:
            box = drawn_box(artist) if artist.get_in_layout() else None
            if box is None:
                continue
            right[col] = max(right[col], (box.x1 - frame.x1) * to_pt)
            left[col] = max(left[col], (frame.x0 - box.x0) * to_pt)
            top[row] = max(top[row], (box.y1 - frame.y1) * to_pt)
            bottom[row] = max(bottom[row], (frame.y0 - box.y0) * to_pt)
    width_pt, height_pt = (72.0 * x for x in fig.get_size_inches())
    head = PANEL_PAD_PT
    suptitle = fig._suptitle
    if suptitle is not None and suptitle.get_visible():
        suptitle.set_y(1.0 - PANEL_PAD_PT / height_pt)
        suptitle.set_va("top")
        head += size_pt(suptitle)[1] + PANEL_PAD_PT
    foot = PANEL_PAD_PT
    if below is not None:
        below.set_bbox_to_anchor((0.5, PANEL_PAD_PT / height_pt), transform=fig.transFigure)
        below.set_loc("lower center")
        foot += size_pt(below)[1] + PANEL_PAD_PT
    side_gap = max((right[c] + left[c + 1] + PANEL_PAD_PT for c in range(ncols - 1)), default=0.0)
    row_gap = max((bottom[r] + top[r + 1] + PANEL_PAD_PT for r in range(nrows - 1)), default=0.0)
    x0, x1 = PANEL_PAD_PT + left[0], width_pt - PANEL_PAD_PT - right[-1]
    y1, y0 = height_pt - head - top[0], foot + bottom[-1]
    panel_w = (x1 - x0 - (ncols - 1) * side_gap) / ncols
    panel_h = (y1 - y0 - (nrows - 1) * row_gap) / nrows
    if panel_w <= 0.0 or panel_h <= 0.0:  # texts larger than the figure: let the engine try
        return
    grid.update(
        left=x0 / width_pt,
        right=x1 / width_pt,
        bottom=y0 / height_pt,
        top=y1 / height_pt,
        wspace=side_gap / panel_w,
        hspace=row_gap / panel_h,
    )
    # GridSpec.update moves the axes of pyplot's figures only.
    for ax in axes:
        ax.set_position(ax.get_subplotspec().get_position(fig))
    _drop_layout_engine(fig)


def laid_out(fig: Figure) -> RendererBase:
    """Lay ``fig`` out (its layout engine) without rendering it; the renderer that measures it.

    What placing labels needs (the axes where they will be, text sizes in pixels at the
    figure's dpi); rendering is left to ``savefig``.
    """
    fig.draw_without_rendering()
    return fig.canvas.get_renderer()


def keep_layout(fig: Figure, added: Iterable[Artist], renderer: RendererBase) -> None:
    """Keep the layout of ``fig``, laid out by :func:`laid_out` before ``added`` were drawn on it,
    if they change nothing it depends on.

    An artist inside the frame of its axes cannot (the frame is inside what the layout keeps
    clear for the axes): if every added one is, the layout engine is switched off and saving
    renders the figure as it is laid out now (its labels were placed for this layout; a resize
    would not move them either). If one reaches past, the engine stays: saving lays the figure
    out again, around them, as it did before they were measured.
    """
    for artist in added:
        ax = artist.axes
        box = artist.get_window_extent(renderer)
        frame = ax.bbox if ax is not None else fig.bbox
        if not (
            frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1
        ):
            return
    _drop_layout_engine(fig)


def legend_inside(ax: Axes, **kwargs: object) -> Legend:
    """``ax.legend(**kwargs)`` for a legend inside the axes (a ``loc`` such as ``"upper left"``,
    no ``bbox_to_anchor``), left out of the layout.

    Matplotlib places it within the axes' frame, which the layout keeps room for anyway: the
    layout is the same without measuring it (twice, in constrained layout's two passes), and
    so are the pixels (``tests/plots/test_canvas.py``).
    """
    if "bbox_to_anchor" in kwargs:
        raise ValueError("legend_inside: bbox_to_anchor may put it outside its axes; use ax.legend")
    legend = ax.legend(**kwargs)
    legend.set_in_layout(False)
    return legend


def _drop_layout_engine(fig: Figure) -> None:
    """No layout engine at all (not a placeholder, for which ``savefig`` makes its extra pass),
    whatever the rcParams would choose for a figure without one."""
    import matplotlib

    with matplotlib.rc_context(
        {"figure.autolayout": False, "figure.constrained_layout.use": False}
    ):
        fig.set_layout_engine(None)


def save_png(fig: Figure, path: Path | str, dpi: int = 120) -> Path:
    """Write the figure as PNG at ``dpi``; returns the path.

    The pixels of ``fig.savefig(path, dpi=dpi)``, in one pass over the figure instead of two: its
    layout engine, if any, lays it out at ``dpi`` (as ``savefig`` does in its first pass), then
    the figure is rendered without it. The figure keeps its engine and dpi afterwards. The file
    is compressed at :data:`PNG_COMPRESS_LEVEL`.
    """
    out = Path(path)
    engine = fig.get_layout_engine()
    dpi_before = fig.dpi
    try:
        if engine is not None:
            fig.dpi = dpi
            engine.execute(fig)
            _drop_layout_engine(fig)
        # Some callers write SVG through here too: the PNG compression is Pillow's, PNG only.
        png = out.suffix.lower() == ".png"
        extra = {"pil_kwargs": {"compress_level": PNG_COMPRESS_LEVEL}} if png else {}
        fig.savefig(out, dpi=dpi, **extra)
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
            fig.dpi = dpi_before
    return out
