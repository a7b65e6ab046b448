"""Figures laid out once: save_png writes savefig's bytes (at its zlib level) in one pass, and a
figure laid out for its labels keeps that layout when saved, unless a label reached past the
room the layout made: then it is laid out again around it, as savefig would."""

from __future__ import annotations

import io

import numpy as np
import pytest
from matplotlib.layout_engine import ConstrainedLayoutEngine

from formation_dfd.plots.canvas import (
    PNG_COMPRESS_LEVEL,
    RESULTS_DPI,
    few_ticks,
    keep_layout,
    laid_out,
    lay_out_panels,
    legend_inside,
    new_figure,
    save_png,
    time_labels_on_bottom_row,
)


def _figure():
    fig = new_figure(4.0, 3.0, dpi=RESULTS_DPI)
    ax = fig.subplots()
    ax.plot([0.0, 1.0], [0.0, 1.0])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return fig, ax


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=RESULTS_DPI)
    return buf.getvalue()


def test_labels_inside_the_frame_keep_the_layout_and_the_image():
    fig, ax = _figure()
    renderer = laid_out(fig)
    before = ax.get_position().get_points().copy()
    note = ax.annotate("inside", (0.5, 0.5))
    keep_layout(fig, [note], renderer)
    np.testing.assert_array_equal(ax.get_position().get_points(), before)
    assert not isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)  # saved as laid out
    # The same image as before: laid out, labelled, then laid out again by savefig.
    reference, ref_ax = _figure()
    laid_out(reference)
    ref_ax.annotate("inside", (0.5, 0.5))
    assert _png(fig) == _png(reference)


def test_a_label_past_the_frame_gets_the_figure_laid_out_around_it():
    fig, ax = _figure()
    renderer = laid_out(fig)
    before = ax.get_position().get_points().copy()
    note = ax.annotate(
        "a long label right of the axes", (1.0, 0.5), xytext=(40, 0), textcoords="offset points"
    )
    keep_layout(fig, [note], renderer)
    assert isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine)  # laid out when saved
    image = _png(fig)
    assert ax.get_position().get_points()[1, 0] < before[1, 0]  # the axes made room on the right
    assert note.get_window_extent(renderer).x1 <= fig.bbox.x1
    # What the plot functions did before: laid out, labelled, then laid out again by savefig.
    reference, ref_ax = _figure()
    laid_out(reference)
    ref_ax.annotate(
        "a long label right of the axes", (1.0, 0.5), xytext=(40, 0), textcoords="offset points"
    )
    assert image == _png(reference)


def _busy_figure():
    # Constrained layout with what it must make room for: tick labels, a title, a legend
    # beside the axes, a figure legend and a suptitle.
    fig = new_figure(6.0, 3.5)
    axes = fig.subplots(1, 2)
    for k, ax in enumerate(axes):
        ax.plot(np.linspace(0, 300, 3001), np.sin(np.linspace(0, 30, 3001)) * 10**k, label="a")
        ax.set_yscale("log" if k else "linear")
        ax.set_title(f"panel {k}")
        ax.set_xlabel("t (s)")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.legend(handles=axes[0].get_lines(), loc="outside lower center")
    fig.suptitle("a figure")
    return fig


def _pixels(path):
    from PIL import Image

    with Image.open(path) as image:
        return image.mode, image.size, image.tobytes()


def test_save_png_writes_savefigs_bytes_in_one_pass(tmp_path):
    ours, theirs, default = _busy_figure(), _busy_figure(), _busy_figure()
    engine = ours.get_layout_engine()
    save_png(ours, tmp_path / "ours.png", dpi=RESULTS_DPI)
    theirs.savefig(
        tmp_path / "theirs.png", dpi=RESULTS_DPI, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL}
    )
    assert (tmp_path / "ours.png").read_bytes() == (tmp_path / "theirs.png").read_bytes()
    # Its compression changes the file, not the image: savefig's own (zlib level 6) pixels.
    default.savefig(tmp_path / "default.png", dpi=RESULTS_DPI)
    assert PNG_COMPRESS_LEVEL != 6
    assert (tmp_path / "ours.png").read_bytes() != (tmp_path / "default.png").read_bytes()
    assert _pixels(tmp_path / "ours.png") == _pixels(tmp_path / "default.png")
    # The figure keeps its layout engine and its dpi.
    assert ours.get_layout_engine() is engine
    assert ours.dpi == theirs.dpi == 100


def test_save_png_of_a_figure_without_layout_engine(tmp_path):
    ours, theirs = _busy_figure(), _busy_figure()
    for fig in (ours, theirs):
        fig.set_layout_engine("none")
    save_png(ours, tmp_path / "ours.png", dpi=90)
    theirs.savefig(tmp_path / "theirs.png", dpi=90)
    assert _pixels(tmp_path / "ours.png") == _pixels(tmp_path / "theirs.png")


def _legend_figure(inside: bool):
    fig, ax = _figure()
    ax.plot([0.0, 1.0], [1.0, 0.0], label="a rather long entry")
    ax.set_title("title")
    kwargs = {"loc": "upper left", "fontsize": 7}
    legend = legend_inside(ax, **kwargs) if inside else ax.legend(**kwargs)
    return fig, ax, legend


def test_a_legend_inside_its_axes_is_left_out_of_the_layout_and_changes_no_pixel(tmp_path):
    ours, ours_ax, legend = _legend_figure(inside=True)
    theirs, theirs_ax, _ = _legend_figure(inside=False)
    assert not legend.get_in_layout()
    save_png(ours, tmp_path / "ours.png", dpi=RESULTS_DPI)
    save_png(theirs, tmp_path / "theirs.png", dpi=RESULTS_DPI)
    np.testing.assert_array_equal(
        ours_ax.get_position().get_points(), theirs_ax.get_position().get_points()
    )
    assert _pixels(tmp_path / "ours.png") == _pixels(tmp_path / "theirs.png")
    # The legend does lie inside the frame the layout kept for its axes.
    renderer = ours.canvas.get_renderer()
    box, frame = legend.get_window_extent(renderer), ours_ax.bbox
    assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1


def test_legend_inside_refuses_a_legend_anchored_elsewhere():
    _, ax, _ = _legend_figure(inside=False)
    with pytest.raises(ValueError, match="bbox_to_anchor"):
        legend_inside(ax, loc="upper left", bbox_to_anchor=(1.01, 1.0))


def test_save_png_writes_svg_too_without_pillows_options(tmp_path):
    # The design stage writes its figures as SVG through the same function: the PNG
    # compression option is Pillow's and must not reach the SVG writer.
    import matplotlib

    matplotlib.use("Agg")
    from formation_dfd.plots.canvas import new_figure, save_png

    fig = new_figure(2.0, 2.0)
    fig.subplots().plot([0, 1], [0, 1])
    out = save_png(fig, tmp_path / "f.svg")
    assert out.read_text().lstrip().startswith("<?xml")


def _grid(nrows: int, ncols: int, y_top: float, hidden: int = 0):
    fig = new_figure(6.4 * ncols, 2.2 * nrows + 0.9, dpi=RESULTS_DPI)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax in axes.flat[len(axes.flat) - hidden :]:
        ax.set_visible(False)
    for k, ax in enumerate(axes.flat):
        ax.plot([0.0, 300.0], [0.0, y_top])
        ax.set_xlim(0.0, 300.0)
        ax.set_ylim(0.0, y_top)
        ax.set_xlabel("t (s)", fontsize=8)
        ax.set_ylabel("|r| (m/s)", fontsize=8)
        ax.set_title(f"vehicle {k + 2}: no alarm", fontsize=8.5, loc="left")
    fig.suptitle("A grid of panels, laid out from its texts", fontsize=10)
    time_labels_on_bottom_row(axes.flat)
    return fig, [ax for ax in axes.flat]


def _boxes_of(fig, axes):
    """Each shown panel's extent with everything it draws (Matplotlib's own measure, the
    one constrained layout uses), and the suptitle's, in pixels."""
    fig.draw_without_rendering()
    renderer = fig.canvas.get_renderer()
    boxes = [ax.get_tightbbox(renderer) for ax in axes if ax.get_visible()]
    return boxes, fig._suptitle.get_window_extent(renderer)


@pytest.mark.parametrize(
    ("nrows", "ncols", "y_top", "hidden"),
    [(4, 2, 0.45, 0), (4, 2, 0.045, 1), (3, 1, 1500.0, 0), (2, 2, 3.0, 1)],
)
def test_panels_laid_out_from_their_texts_fit_the_figure_and_do_not_overlap(
    nrows, ncols, y_top, hidden
):
    fig, axes = _grid(nrows, ncols, y_top, hidden)
    lay_out_panels(few_ticks(fig), axes)
    assert fig.get_layout_engine() is None
    boxes, title = _boxes_of(fig, axes)
    frame = fig.bbox
    for box in [*boxes, title]:
        # 1 px: text extents are rounded to whole pixels by the renderer.
        assert frame.x0 - 1 <= box.x0 and box.x1 <= frame.x1 + 1
        assert frame.y0 - 1 <= box.y0 and box.y1 <= frame.y1 + 1
    for i, a in enumerate(boxes):
        assert a.y1 <= title.y0 + 1
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b), (a, b)
    # Not wasteful either: the panels take about as much of the figure as constrained layout
    # gives them. Measured: 1.0 to 2.0 % of the figure less, 5.9 % in the grid with a hidden
    # cell (the panel above it shows its time labels, and one gap serves every row); 8 %
    # leaves 2 % for another Matplotlib's text metrics.
    ours = sum(ax.bbox.width * ax.bbox.height for ax in axes if ax.get_visible())
    fig2, axes2 = _grid(nrows, ncols, y_top, hidden)
    few_ticks(fig2).draw_without_rendering()
    theirs = sum(ax.bbox.width * ax.bbox.height for ax in axes2 if ax.get_visible())
    assert abs(ours - theirs) <= 0.08 * fig.bbox.width * fig.bbox.height


def test_panels_with_a_legend_below_keep_it_under_them():
    fig, axes = _grid(2, 2, 1.0)
    legend = fig.legend(handles=axes[0].get_lines(), labels=["a line"], loc="lower center")
    lay_out_panels(few_ticks(fig), axes, below=legend)
    boxes, _ = _boxes_of(fig, axes)
    under = legend.get_window_extent(fig.canvas.get_renderer())
    assert under.y0 >= fig.bbox.y0 - 1
    assert all(under.y1 <= box.y0 + 1 for box in boxes)


def test_the_modules_examples_run_as_written():
    # plots.canvas is not behind formation_dfd.__all__, whose modules' examples
    # tests/test_docstring_examples.py runs: its own are run here.
    import doctest

    import formation_dfd.plots.canvas as canvas

    failed, tried = doctest.testmod(canvas, optionflags=doctest.ELLIPSIS)
    assert tried >= 6 and failed == 0
