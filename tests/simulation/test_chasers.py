"""The spacing headline: followers in formation apart from those chasing a faulty vehicle."""

import math

import numpy as np
import pytest

from formation_dfd.cli.run import format_headline
from formation_dfd.results.result import upstream_fault_onset
from formation_dfd.scenarios import load_scenario
from formation_dfd.simulation import simulate


def brute_force_upstream(links, onset):
    """Every vehicle reachable from each one by links, found by repeated closure."""
    n = len(links)
    reach = np.zeros((n, n), dtype=bool)
    for v, row in enumerate(links):
        reach[v, [j for j in row if j >= 0]] = True
    for _ in range(n):
        reach = reach | (reach.astype(int) @ reach.astype(int) > 0)
    chain = np.array([min(onset[reach[v]], default=math.inf) for v in range(n)])
    sources = [frozenset(np.flatnonzero(reach[v] & np.isfinite(onset)).tolist()) for v in range(n)]
    return chain, sources


def test_upstream_onset_matches_brute_force_on_shuffled_graphs():
    rng = np.random.default_rng(3)
    for _ in range(30):
        n = int(rng.integers(2, 12))
        order = rng.permutation(n)  # the leader and the topological order are not the ids
        links = np.full((n, 2), -1)
        for k in range(1, n):
            preds = rng.choice(order[:k], size=min(k, int(rng.integers(1, 3))), replace=False)
            links[order[k], : len(preds)] = preds
        onset = np.where(rng.random(n) < 0.3, rng.uniform(0, 100, n), math.inf)
        chain, sources = upstream_fault_onset(links, onset)
        want_chain, want_sources = brute_force_upstream(links, onset)
        np.testing.assert_array_equal(chain, want_chain)
        assert sources == want_sources


def test_a_long_reversed_string_is_linear():
    # Vehicle k senses k + 1 (the leader is the last id): the pass must not recurse nor rescan.
    n = 50_000
    links = np.append(np.arange(1, n), -1)[:, None]
    onset = np.full(n, math.inf)
    onset[n - 3] = 7.0
    chain, sources = upstream_fault_onset(links, onset)
    assert np.all(chain[: n - 3] == 7.0) and np.all(np.isinf(chain[n - 3 :]))
    assert sources[0] == {n - 3} and sources[n - 3] == frozenset()


@pytest.fixture(scope="module")
def paper_runs():
    # The paper's faults without its detectors (nobody re-links), and with the paper's re-links
    # scheduled.
    sc = load_scenario("paper").override(duration=200.0, detection={"enabled": False})
    relink = load_scenario("paper-relink").override(duration=200.0)
    return simulate(sc, seed=0), simulate(relink, seed=0)


def test_without_recovery_every_follower_behind_a_fault_chases(paper_runs):
    r, _ = paper_runs
    form = r.summary()["formation"]
    healthy, chasers = form["spacing_error_m"], form["chasing_spacing_error_m"]
    # The string 1<-2<-...<-9 with 2 and 6 faulty at 150 s: 3, 4, 5 chase 2; 7, 8, 9 chase 2, 6.
    assert {v: s["chasing"] for v, s in chasers.items()} == {
        "3": [2], "4": [2], "5": [2], "7": [2, 6], "8": [2, 6], "9": [2, 6]
    }  # fmt: skip
    for s in chasers.values():
        assert (s["from_s"], s["to_s"]) == (150.0, 200.0) and s["samples"] == 501
    # In formation: 60 s to the last sample before the faults, for every follower; the tail
    # follower kept 0.13 m on average there (measured), so 0.2 m is noise margin, while the
    # chasers behind healthy predecessors are metres off (measured 5.0 m for vehicle 4).
    for s in healthy.values():
        assert (s["from_s"], s["to_s"], s["samples"]) == (60.0, 149.9, 900)
        assert s["mean"] < 0.2
    assert chasers["4"]["mean"] > 2.0
    # The two tables partition a healthy follower's samples after 60 s.
    err, t = r.spacing_error(), r.time
    for v in ("4", "9"):
        after = err[t >= 60.0, int(v) - 1]
        total = healthy[v]["mean"] * healthy[v]["samples"] + chasers[v]["mean"] * 501
        assert total == pytest.approx(after.sum(), rel=1e-12)


def test_relinks_end_the_chase(paper_runs):
    _, r = paper_runs
    chasers = r.summary()["formation"]["chasing_spacing_error_m"]
    # Scenario paper-relink: 3 senses 1 from 154 s, 7 senses 5 from 159 s (samples 0.1 s apart).
    assert chasers["4"]["to_s"] == pytest.approx(153.9)
    assert chasers["9"]["to_s"] == pytest.approx(158.9)
    assert chasers["9"]["chasing"] == [2, 6]
    healthy = r.summary()["formation"]["spacing_error_m"]
    assert healthy["4"]["to_s"] == 200.0 and healthy["4"]["samples"] == 1401 - 40


def test_headline_shows_both_tables_with_their_samples(paper_runs):
    text = format_headline(paper_runs[0].summary())
    formation, chasers = text.split("chasers (m):")
    assert "after 60 s" in formation and "60-149.9 s" in formation
    rows = [line.split() for line in chasers.splitlines() if line[:9].strip().isdigit()]
    assert [row[0] for row in rows] == ["3", "4", "5", "7", "8", "9"]
    assert all(row[4] == "150-200" for row in rows)
    assert rows[-1][-2:] == ["2,", "6"]
