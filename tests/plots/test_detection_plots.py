"""The detectors' figures show what the loop did: the thresholds of the traces, an alarm marker
at every alarm's time, the line broken where a slot watches another vehicle, every axis
labelled and no two labels on top of each other."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.text import Annotation

from formation_dfd.plots.detection import (
    MAX_PANELS,
    alarm_rms,
    plot_fig6,
    plot_recovery_paths,
    plot_residue_rms,
    plot_self_check,
    watch_segments,
)
from formation_dfd.plots.run import plot_run
from formation_dfd.results.detection import classify_alarms
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate

# Without the own-consistency check: the faulty 6 then raises alarms about its predecessors
# and re-links up the string, which gives the figures broken lines to draw.
DETECTION = {
    "enabled": True,
    "thresholds": "analytic",
    "evaluation": "rms",
    "self_check_limit": 0.0,
}


@pytest.fixture(scope="module")
def paper():
    """The paper's experiment with detectors and recovery (200 s: past every alarm)."""
    sc = load_scenario("paper").override(duration=200.0, detection=DETECTION)
    return simulate(sc, seed=0)


@pytest.fixture(scope="module")
def figures(paper):
    figs = {
        "residue_rms": plot_residue_rms(paper),
        "fig6": plot_fig6(paper),
        "recovery_paths": plot_recovery_paths(paper),
    }
    for fig in figs.values():
        fig.canvas.draw()
    return figs


def lines_by_gid(fig, prefix: str) -> dict:
    """``gid -> [Line2D, ...]`` of the figure's lines whose gid starts with ``prefix``."""
    out: dict = {}
    for ax in fig.axes:
        for line in ax.lines:
            gid = line.get_gid()
            if gid and gid.startswith(prefix):
                out.setdefault(gid, []).append(line)
    return out


def test_the_paper_run_has_what_the_figures_must_show(paper):
    # Measured: 3 detects 2 and 7 detects 6 (1.4 s), then both re-link; vehicle 6, faulty,
    # raises four false alarms and re-links four times. If the loop changes, this says so
    # before the figure tests below fail for another reason.
    summary = paper.summary()["detection"]
    assert {v: d["detected_by"] for v, d in summary["detections"].items()} == {"2": 3, "6": 7}
    assert [s.watched for s in watch_segments(paper, 3)] == [2, 1]
    assert len(watch_segments(paper, 6)) >= 3


@pytest.mark.parametrize("name", ["residue_rms", "fig6", "recovery_paths"])
def test_every_axis_is_labelled(figures, name):
    axes = [ax for ax in figures[name].axes if ax.get_visible()]
    assert axes
    for ax in axes:
        assert ax.get_ylabel().strip(), (name, ax.get_title())
        if ax.get_xlabel().strip():
            continue
        # A panel above another on the same time range leaves its time labels to the lowest.
        assert not ax.xaxis.get_tick_params()["labelbottom"], (name, ax.get_title())
        figures[name].draw_without_rendering()  # where the layout puts them, in pixels
        box = ax.get_window_extent()
        below = [
            other
            for other in axes
            if other.get_xlim() == ax.get_xlim()
            and other.get_window_extent().y1 < box.y0
            and other.get_window_extent().x0 < (box.x0 + box.x1) / 2 < other.get_window_extent().x1
        ]
        assert any(other.get_xlabel().strip() for other in below), (name, ax.get_title())


@pytest.mark.parametrize("name", ["residue_rms", "fig6"])
def test_thresholds_drawn_are_the_traces_thresholds(paper, figures, name):
    drawn = lines_by_gid(figures[name], "threshold/")
    expected = set()
    watchers = range(2, 10) if name == "residue_rms" else (3, 7)
    for w in watchers:
        for seg in watch_segments(paper, w):
            expected.add(f"threshold/{w}/{seg.watched}/{seg.slot}/{seg.start}")
            want = paper.traces.threshold[seg.start : seg.stop, w - 1, seg.slot]
            assert np.all(np.isfinite(want))
            for line in drawn.get(f"threshold/{w}/{seg.watched}/{seg.slot}/{seg.start}", []):
                np.testing.assert_array_equal(line.get_ydata(), want)
                np.testing.assert_array_equal(line.get_xdata(), paper.time[seg.start : seg.stop])
    assert set(drawn) == expected
    # Overview and zoom each draw it in the residue figure; Fig. 6 once.
    assert {len(v) for v in drawn.values()} == ({2} if name == "residue_rms" else {1})


def test_rms_lines_are_the_traces_and_break_where_the_watched_vehicle_changes(paper, figures):
    drawn = lines_by_gid(figures["residue_rms"], "rms/")
    spans = {}
    for gid, lines in drawn.items():
        _, w, j, slot, start, axis = gid.split("/")
        w, j, slot, start = int(w), int(j), int(slot), int(start)
        k = "xy".index(axis)
        for line in lines:
            stop = start + len(line.get_xdata())
            assert (paper.traces.watched[start:stop, w - 1, slot] == j - 1).all(), gid
            np.testing.assert_array_equal(
                line.get_ydata(), paper.traces.rms[start:stop, w - 1, slot, k]
            )
            spans[(w, j)] = (paper.time[start], paper.time[stop - 1])
    # Vehicle 3 watched 2 until its alarm, then 1: two lines, the first ends before the second.
    assert spans[(3, 2)][1] < spans[(3, 1)][0]
    alarm = next(a for a in paper.detection.alarms if a.watcher == 3)
    assert spans[(3, 2)][1] <= alarm.time_s <= spans[(3, 1)][0]


def test_alarm_markers_sit_at_the_alarm_times(paper, figures):
    fig = figures["residue_rms"]
    markers = lines_by_gid(fig, "alarm/")
    kinds = classify_alarms(paper)
    assert sum(len(v) for v in markers.values()) == 2 * len(kinds)  # overview and zoom
    for alarm, kind in kinds:
        gid = f"alarm/{alarm.watcher}/{alarm.watched}/{kind}"
        at = [(m.get_xdata()[0], m.get_ydata()[0], m.axes.get_ylim()[1]) for m in markers[gid]]
        hits = [(x, y, top) for x, y, top in at if x == alarm.time_s]
        assert len(hits) >= 2, (gid, at)
        for _, y, top in hits:
            assert y == min(alarm_rms(paper, alarm), top)  # a plan alarm: its slot's rms
        # A detection is a filled marker, a false alarm a hollow one.
        filled = markers[gid][0].get_markerfacecolor() != "white"
        assert filled == (kind == "detection")
    # Fig. 6 draws each alarm of its watchers as a vertical line at its time.
    lines = lines_by_gid(figures["fig6"], "alarm/")
    for alarm, kind in kinds:
        if alarm.watcher in (3, 7):
            (line,) = lines[f"alarm/{alarm.watcher}/{alarm.watched}/{kind}"]
            assert tuple(line.get_xdata()) == (alarm.time_s, alarm.time_s)


def test_detection_delays_are_written_beside_their_markers(paper, figures):
    texts = {
        t.get_text() for ax in figures["residue_rms"].axes for t in ax.texts if t.get_visible()
    }
    for vehicle, d in paper.summary()["detection"]["detections"].items():
        # "(plan)" after it for a detection by the plan channel
        assert any(t.startswith(f"{vehicle}: +{d['delay_s']:.2f} s") for t in texts)
    titles = " ".join(ax.get_title() for ax in figures["fig6"].axes)
    for vehicle, d in paper.summary()["detection"]["detections"].items():
        assert f"detects {vehicle}, {d['delay_s']:.2f} s after" in titles


@pytest.fixture(scope="module")
def paper_checked():
    """The paper's experiment as `paper` flies it: its IMU, the check on (200 s)."""
    return simulate(load_scenario("paper").override(duration=200.0), seed=0)


@pytest.fixture(scope="module")
def self_check_figure(paper_checked, figures):
    fig = plot_self_check(paper_checked)
    fig.canvas.draw()
    figures["self_check"] = fig
    return fig


@pytest.mark.parametrize("name", ["residue_rms", "recovery_paths", "self_check"])
def test_no_two_labels_overlap(figures, self_check_figure, name):
    fig = figures[name]
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        boxes = [
            t.get_window_extent(renderer)
            for t in ax.texts
            if isinstance(t, Annotation) and t.get_text() and t.get_visible()
        ]
        for k, box in enumerate(boxes):
            for other in boxes[k + 1 :]:
                assert not box.overlaps(other), (name, ax.get_title())


def test_recovery_paths_mark_detections_and_relinks_where_they_happened(paper, figures):
    fig = figures["recovery_paths"]
    onset = paper.fault_onset()
    relinks = lines_by_gid(fig, "relink/")
    drawn = 0
    for r in paper.detection.recoveries:
        key = f"relink/{r.vehicle}/{r.time_s:g}"
        if onset[r.vehicle - 1] <= r.time_s:
            assert key not in relinks  # a faulty vehicle's own re-links are counted, not drawn
            continue
        (marker,) = relinks[key]
        xy = paper.traces.state[:, r.vehicle - 1, :2]
        want = [np.interp(r.time_s, paper.time, xy[:, i]) for i in (0, 1)]
        assert [marker.get_xdata()[0], marker.get_ydata()[0]] == want
        drawn += 1
    assert drawn == 2  # 3 and 7 re-link (past 2 and 6)
    detections = lines_by_gid(fig, "alarm/")
    assert set(detections) == {"alarm/3/2/detection", "alarm/7/6/detection"}
    note = " ".join(t.get_text() for t in fig.texts)
    assert "not drawn:" in note


def test_a_fault_free_run_draws_the_residues_whole_and_no_recovery(tmp_path):
    sc = load_scenario("paper").override(
        n_vehicles=4, duration=30.0, faults=[], detection=DETECTION
    )
    result = simulate(sc, seed=1)
    assert result.detection.alarms == ()
    fig = plot_residue_rms(result)
    # No fault and no alarm: no enlarged span, one axes per watcher (2, 3, 4).
    assert len([ax for ax in fig.axes if ax.get_visible()]) == 3
    with pytest.raises(ValueError, match="no fault and no recovery"):
        plot_recovery_paths(result)
    with pytest.raises(ValueError, match=r"watchers \[7\] watch nobody"):
        plot_fig6(result)
    paths = plot_run(result, tmp_path)
    assert "residue_rms" in paths and "fig6" not in paths and "recovery_paths" not in paths
    assert all(p.stat().st_size > 0 for p in paths.values())


def test_a_large_fleet_draws_at_most_max_panels():
    sc = load_scenario("paper").override(
        n_vehicles=MAX_PANELS + 6, duration=6.0, faults=[], detection=DETECTION
    )
    result = simulate(sc, seed=2)
    fig = plot_residue_rms(result)
    assert len([ax for ax in fig.axes if ax.get_visible()]) == MAX_PANELS
    assert f"({MAX_PANELS} of {MAX_PANELS + 5} watchers: " in fig.get_suptitle()
    # A watcher involved in a fault is drawn whatever its id: the tail watches a faulty 21.
    faulty = result.scenario.override(faults=[{"vehicle": MAX_PANELS + 5, "time": 3.0}])
    fig = plot_residue_rms(simulate(faulty, seed=2))
    titles = [ax.get_title(loc="left") for ax in fig.axes if ax.get_title(loc="left")]
    assert len(titles) == MAX_PANELS
    assert any(t.startswith(f"vehicle {MAX_PANELS + 6}") for t in titles)


def test_without_detectors_the_figures_refuse():
    result = simulate(
        load_scenario("paper").override(
            n_vehicles=3, duration=5.0, faults=[], detection={"enabled": False}
        )
    )
    for plot in (plot_residue_rms, plot_fig6):
        with pytest.raises(ValueError, match="no detectors"):
            plot(result)


def test_the_self_check_figure_ends_each_suspects_line_at_its_suspicion(
    paper_checked, self_check_figure
):
    # The paper's two faulty vehicles suspect themselves 0.01 s after their hardovers (their
    # IMU against their commands, D11); the statistic is not kept after that.
    paper = paper_checked
    ax = self_check_figure.axes[0]
    suspects = {
        r.vehicle: r.time_s for r in paper.detection.recoveries if r.outcome == "self_suspect"
    }
    assert sorted(suspects) == [2, 6]
    lines = {line.get_label(): line for line in ax.lines}
    for v, ts in suspects.items():
        (line,) = [line for label, line in lines.items() if label.startswith(f"vehicle {v} ")]
        x, y = line.get_data()
        assert np.nanmax(np.asarray(x)[np.isfinite(np.asarray(y, dtype=float))]) <= ts
        assert any(t.get_text().startswith(f"{v} suspects itself at {ts:.2f} s") for t in ax.texts)
    limit = [line for line in ax.lines if line.get_label().startswith("limit")]
    assert limit and limit[0].get_ydata()[0] == paper.scenario.detection.self_check_limit


def test_the_self_check_figure_refuses_a_run_without_an_imu():
    run = simulate(
        load_scenario("paper").override(
            n_vehicles=2, duration=2.0, faults=[], sensors={"imu": {"enabled": False}}
        ),
        seed=1,
    )
    with pytest.raises(ValueError, match="no IMU check"):
        plot_self_check(run)
