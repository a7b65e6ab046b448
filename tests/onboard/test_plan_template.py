"""The plan channel's fault-free template (onboard.plan_template) and the channel that uses it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from formation_dfd.errors import ModelError
from formation_dfd.onboard.pair import PlanChannel
from formation_dfd.onboard.plan_template import PlanTemplate, learn_plan_template
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation.detector_tables import plan_check_tables
from formation_dfd.trajectories.path import PlanarPath


def test_each_bins_mean_is_the_mean_of_the_samples_in_it_and_gaps_are_interpolated():
    rng = np.random.default_rng(3)
    arcs = [rng.uniform(0.0, 10.0, 500), rng.uniform(20.0, 40.0, 400)]  # 10-20 m never flown
    res = [rng.normal(size=(500, 2)), rng.normal(size=(400, 2))]
    t = learn_plan_template(arcs, res, 40.0, True, 2.0)
    s, r = np.concatenate(arcs), np.concatenate(res)
    for b in range(20):
        inside = (s >= 2.0 * b) & (s < 2.0 * (b + 1))
        assert t.samples[b] == inside.sum()
        if inside.any():  # the mean of the samples of that bin, by a mask (not np.add.at)
            np.testing.assert_allclose(t.mean[b], r[inside].mean(axis=0), rtol=0, atol=1e-12)
            want = r[inside].std(axis=0, ddof=1) if inside.sum() > 1 else np.zeros(2)
            np.testing.assert_allclose(t.spread[b], want, rtol=0, atol=1e-12)
    # Bins 5-9 (10-20 m) lie between bin 4 and bin 10: on the straight line through them.
    for b in range(5, 10):
        w = (b - 4) / 6
        np.testing.assert_allclose(t.mean[b], (1 - w) * t.mean[4] + w * t.mean[10], atol=1e-12)


def test_a_closed_plan_interpolates_round_the_loop_an_open_one_holds_its_ends():
    arcs, res = [np.array([1.5, 2.5])], [np.array([[1.0, 0.0], [3.0, 0.0]])]
    closed = learn_plan_template(arcs, res, 4.0, True, 1.0)
    # Bins 3 and 0 lie between bin 2 (3.0) and bin 1 + 4 (1.0) round the loop: 2/3 and 1/3.
    np.testing.assert_allclose(closed.mean[:, 0], [5 / 3, 1.0, 3.0, 7 / 3], atol=1e-12)
    opened = learn_plan_template(arcs, res, 4.0, False, 1.0)
    np.testing.assert_allclose(opened.mean[:, 0], [1.0, 1.0, 3.0, 3.0], atol=1e-12)
    assert closed.at(4.5) == closed.at(0.5) and closed.at(-0.5) == closed.at(3.5)
    assert opened.at(-3.0) == opened.at(0.0) and opened.at(99.0) == opened.at(3.9)
    assert opened.at(math.nan) == (0.0, 0.0)  # no arc yet: no correction


def test_samples_that_were_not_evaluated_are_left_out():
    arcs = [np.array([0.5, np.nan, 0.5])]
    res = [np.array([[1.0, 1.0], [50.0, 50.0], [np.nan, 0.0]])]
    t = learn_plan_template(arcs, res, 1.0, True, 1.0)
    assert t.samples.tolist() == [1] and t.mean.tolist() == [[1.0, 1.0]]


@pytest.mark.parametrize(
    ("arcs", "res", "length", "bin_m", "message"),
    [
        ([np.zeros(2)], [np.zeros((2, 2))], 10.0, 0.0, "a bin of 0.0 m"),
        ([np.zeros(2)], [np.zeros((2, 2))], 10.0, 11.0, "a bin of 11.0 m"),
        ([np.zeros(2)], [np.zeros((2, 2))], 10.0, math.nan, "a bin of nan m"),
        ([np.zeros(2)], [], 10.0, 1.0, "one residue array per arc array"),
        ([np.zeros(3)], [np.zeros((2, 2))], 10.0, 1.0, "an arc per residue sample"),
        ([np.full(2, np.nan)], [np.zeros((2, 2))], 10.0, 1.0, "no evaluated sample"),
    ],
)
def test_bad_input_is_refused_in_one_line(arcs, res, length, bin_m, message):
    with pytest.raises(ModelError, match=message):
        learn_plan_template(arcs, res, length, True, bin_m)


def test_the_document_reads_back_and_a_bad_one_is_refused():
    t = learn_plan_template(
        [np.array([0.2, 1.7])], [np.array([[0.1, -0.2], [0.3, 0.4]])], 2.0, False, 1.0
    )
    back = PlanTemplate.from_dict(t.to_dict())
    assert back.at(0.5) == t.at(0.5) and back.at(1.5) == t.at(1.5) and not back.closed
    assert back.spread.tolist() == [[0.0, 0.0], [0.0, 0.0]]  # one sample a bin: no spread
    for doc, message in [
        ({}, "needs bin_m"),
        ({**t.to_dict(), "mean_m_s": [1.0, 2.0]}, "lists of \\[x, y\\] per bin"),
        ({**t.to_dict(), "spread_m_s": [[0.0, 0.0]]}, "lists of \\[x, y\\] per bin"),
        ({k: v for k, v in t.to_dict().items() if k != "spread_m_s"}, "spread_m_s"),
        ({**t.to_dict(), "bin_m": 0.0}, "are > 0 m"),
        ({**t.to_dict(), "mean_m_s": [[math.nan, 0.0], [0.0, 0.0]]}, "means finite"),
    ]:
        with pytest.raises(ModelError, match=message):
            PlanTemplate.from_dict(doc)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-50.0, 150.0), min_size=1, max_size=40),
    st.floats(0.3, 20.0),
    st.booleans(),
)
def test_property_every_bin_lies_within_the_range_of_the_samples(arcs, bin_m, closed):
    # A mean of samples, or a linear interpolation between such means, cannot leave the range
    # of the samples; nor can an open plan's clipped ends.
    s = np.array(arcs)
    r = np.stack((np.sin(s), np.cos(3 * s)), axis=1)
    t = learn_plan_template([s], [r], 100.0, closed, bin_m)
    assert t.mean.shape == (math.ceil(100.0 / bin_m - 1e-9), 2)
    assert np.all(t.mean >= r.min(axis=0) - 1e-12) and np.all(t.mean <= r.max(axis=0) + 1e-12)
    assert t.samples.sum() == s.size  # every sample lands in a bin (wrapped or clipped)


def _channel(template=None):
    scenario = load_scenario("paper").override(
        n_vehicles=2, faults=[], relinks=[], detection={"plan_check": True}
    )
    return PlanChannel(PlanarPath.square(), plan_check_tables(scenario), False, template)


def test_the_channel_holds_r_less_the_template_at_its_arc_and_nothing_else_moves():
    # Two channels fed the same samples of a vehicle weaving along the square's first leg:
    # one without a template, one with. Their states stay equal (the template does not feed
    # back), and at every step the second one's r is the first one's less the template read
    # at the arc of the last look-up, to the bit.
    rng = np.random.default_rng(5)
    mean = rng.normal(scale=0.2, size=(400, 2))
    template = PlanTemplate(1.0, 400.0, True, mean, np.ones(400, dtype=np.int64), 0 * mean)
    plain, shifted = _channel(), _channel(template)
    y0, v0 = np.array([10.0, 0.0]), np.array([1.0, 0.0])
    plain.start(y0, v0)
    shifted.start(y0, v0)
    for k in range(10, 2000):  # from a look-up step: the arc is known from the first
        y = y0 + v0 * k * 0.01 + np.array([0.0, 0.3 * math.sin(0.02 * k)])
        plain.step(k, y)
        shifted.step(k, y)
        assert shifted.arc == plain.arc
        mx, my = template.at(plain.arc)
        assert shifted.vector.tolist() == [plain.vector[0] - mx, plain.vector[1] - my]
        assert shifted.size == math.hypot(plain.vector[0] - mx, plain.vector[1] - my)
        assert shifted.threshold == plain.threshold
        np.testing.assert_array_equal(shifted.w, plain.w)
    assert 10.0 < plain.arc < 30.5  # the vehicle flew the first leg (arcs of the square, m)


def test_a_zero_template_changes_no_bit():
    zeros = np.zeros((400, 2))
    zero = PlanTemplate(1.0, 400.0, True, zeros, np.ones(400, dtype=np.int64), zeros)
    plain, shifted = _channel(), _channel(zero)
    for ch in (plain, shifted):
        ch.start(np.array([0.0, 0.0]), np.array([1.0, 0.0]))
    for k in range(1, 500):
        y = np.array([0.011 * k, 0.002 * k * k / 500])
        assert plain.step(k, y) == shifted.step(k, y)
