"""A figure laid out once for its labels keeps that layout when saved, unless a label reached
past the room the layout made: then it is laid out again around it, as savefig would."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.layout_engine import ConstrainedLayoutEngine

from formation_dfd.plots.canvas import RESULTS_DPI, keep_layout, laid_out, new_figure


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
    after = ax.get_position().get_points()
    assert after[1, 0] < before[1, 0]  # the axes made room on the right
    assert note.get_window_extent(renderer).x1 <= fig.bbox.x1
    # What the plot functions did before: laid out, labelled, then laid out again by savefig.
    reference, ref_ax = _figure()
    laid_out(reference)
    ref_ax.annotate(
        "a long label right of the axes", (1.0, 0.5), xytext=(40, 0), textcoords="offset points"
    )
    assert _png(fig) == _png(reference)
