"""The side-by-side table: the paper's numbers, our reading of the stages' files, the verdicts.

Inputs are small hand-made documents with the keys the stages write, so that each verdict
rule is tested on both sides of its boundary; test_paper.py checks the table of the real chain
against the experiment's own summary.
"""

from __future__ import annotations

import copy

import pytest

from formation_dfd.report.table import (
    MATCH_TOLERANCE,
    PAPER_VALUES,
    VERDICTS,
    build_table,
    table_markdown,
)


def _solution(gamma, mu, status="optimal"):
    return {"gamma": gamma, "mu": mu, "status": status}


def _design():
    return {
        "designs": {
            "followers": {
                "chosen": "conditioned",
                "conditioned": _solution(0.117, 0.3),
                "settings": {"noise_m": 0.05},
            },
            "leader": {
                "chosen": "conditioned",
                "conditioned": _solution(0.172, 1.0),
                "settings": {"noise_m": 0.1},
            },
        },
        "studies": {
            "prop1_as_printed_mu1": {
                "chosen": "optimal",
                "optimal": _solution(8.7e-4, 1.0, "optimal_inaccurate"),
            }
        },
    }


def _fit(v, omega, xi, at_bound=False):
    return {"vehicle": v, "omega": omega, "xi": xi, "at_bound": at_bound}


def _identification(scale=1.0):
    paper = PAPER_VALUES["identified"]["value"]
    printed = [_fit(int(v), w * scale, z) for v, (w, z) in paper.items()]
    return {
        "cases": {
            "printed_ideal": {"vehicles": printed},
            "printed_noisy": {"vehicles": [dict(f, at_bound=f["vehicle"] == 8) for f in printed]},
            "plan_equivalent_noisy": {"vehicles": [dict(f, omega=0.3) for f in printed]},
        }
    }


def _checks():
    return {
        "fault_time_s": 150.0,
        "window_s": 1.0,
        "faulty": [2, 6],
        "detections": {
            "2": {"detected_by": 3, "time_s": 151.43, "delay_s": 1.43},
            "6": {"detected_by": 7, "time_s": 151.37, "delay_s": 1.37},
        },
        "alarm_counts": {"detection": 2, "faulty_watcher": 5},
        "corner_window_s": [95.0, 110.0],
        "corner_alarms_by_healthy": [],
        "quiet_alarms_in_window": [],
        "quiet_alarms_whole_run": [],
        "spacing_error_m": {"175": {"3": 0.09, "9": 0.31}, "260": {"3": 0.01, "9": 0.05}},
        "thresholds_m": {v: 0.1697 for v in "3456789"} | {"2": 0.1847},
        "links_at_end": {"3": [1], "7": [5]},
    }


def _table(**changes):
    parts = {
        "design": _design(),
        "identification": _identification(),
        "checks": _checks(),
        "first_order": {"threshold": 0.0625, "min_detectable_fault": 0.28},
    }
    parts.update(changes)
    return build_table(**parts)


def _row(rows, start):
    (row,) = [r for r in rows if r["quantity"].startswith(start)]
    return row


def test_every_row_is_complete_and_its_verdict_known():
    rows = _table()
    for r in rows:
        assert set(r) >= {"group", "quantity", "paper", "ours", "difference", "verdict", "note"}
        assert r["verdict"] in VERDICTS
        assert all(isinstance(r[k], str) for k in ("paper", "ours", "difference", "note"))
    # where the paper gives no number, the row says so instead of a value
    for r in rows:
        if r["verdict"] == "paper gives none":
            assert r["paper_value"] is None


def test_faster_detection_by_the_same_vehicle_is_better_slower_worse():
    row = _row(_table(), "delay of the detection of vehicle 2")
    assert (row["verdict"], row["difference"], row["our_value"]) == ("better", "-2.57 s", 1.43)
    checks = _checks()
    checks["detections"]["2"]["delay_s"] = 4.5
    assert _row(_table(checks=checks), "delay of the detection of vehicle 2")["verdict"] == "worse"
    checks["detections"]["2"].update(delay_s=1.0, detected_by=4)
    assert (
        _row(_table(checks=checks), "delay of the detection of vehicle 2")["verdict"] == "differs"
    )
    del checks["detections"]["6"]
    row = _row(_table(checks=checks), "delay of the detection of vehicle 6")
    assert (row["ours"], row["verdict"]) == ("not detected", "worse")


def test_the_papers_chain_gets_its_own_rows_beside_ours():
    checks = _checks()
    assert not [r for r in _table(checks=checks) if "paper's chain" in r["quantity"]]
    checks["paper_chain"] = {
        "scenario": "paper-original",
        "detections": {
            "2": {"detected_by": 3, "time_s": 151.43, "delay_s": 1.43},
            "6": {"detected_by": 5, "time_s": 155.0, "delay_s": 5.0},
        },
        "missed": [],
        "alarm_counts": {},
        "thresholds_m": {},
    }
    checks["detections"]["2"]["delay_s"] = 0.77
    rows = _table(checks=checks)
    (ours,) = [r for r in rows if r["quantity"] == "delay of the detection of vehicle 2's hardover"]
    theirs = _row(rows, "delay of the detection of vehicle 2's hardover, paper's chain")
    assert (ours["our_value"], theirs["our_value"]) == (0.77, 1.43)
    assert "paper-original" in theirs["quantity"] and "D10" in theirs["note"]
    other = _row(rows, "delay of the detection of vehicle 6's hardover, paper's chain")
    assert other["verdict"] == "differs"  # found by 5, not the paper's 7


def test_a_false_alarm_at_the_corner_or_in_4_5_8_9_is_worse_than_the_papers_none():
    assert _row(_table(), "false alarms at the corner")["verdict"] == "matches"
    checks = _checks()
    checks["corner_alarms_by_healthy"] = [{"watcher": 4}]
    checks["quiet_alarms_in_window"] = [{"watcher": 8}, {"watcher": 9}]
    rows = _table(checks=checks)
    assert _row(rows, "false alarms at the corner")["verdict"] == "worse"
    row = _row(rows, "alarms by vehicles 4, 5, 8, 9 over [t_f")
    assert (row["ours"], row["verdict"]) == ("2", "worse")


@pytest.mark.parametrize(
    ("scale", "verdict"),
    [
        (1.0, "matches"),
        (1 + MATCH_TOLERANCE * 0.99, "matches"),
        (1 + MATCH_TOLERANCE * 1.01, "differs"),
    ],
)
def test_an_identified_omega_matches_within_the_tolerance(scale, verdict):
    rows = _table(identification=_identification(scale))
    assert _row(rows, "ω of vehicle 4")["verdict"] == verdict


def test_the_identification_rows_say_which_fit_and_a_failed_fit_is_no_value():
    rows = _table()
    note = _row(rows, "ω of vehicle 8")["note"]
    assert "Printed-law fit" in note and "Plan-law fit" in note
    assert "fit at its bound (no fit)" in note  # the noisy printed fit of 8 hit its bound
    assert "0.300" in note  # the plan-law value


def test_the_gamma_rows_give_the_papers_box_at_mu_1_beside_the_detectors_design():
    rows = _table()
    printed = _row(rows, "γ, Prop. 1 as printed")
    assert (printed["paper_value"], printed["our_value"]) == (0.8, 8.7e-4)
    assert "optimal_inaccurate" in printed["ours"]
    ours = _row(rows, "γ, the followers' design")
    assert ours["our_value"] == 0.117 and "μ = 0.3" in ours["ours"]
    assert _row(rows, "γ, the leader's design")["verdict"] == "paper gives none"
    mu = _row(rows, "μ, the slack LMI's scalar")
    assert mu["verdict"] == "not comparable" and mu["difference"] == "—"
    assert (mu["paper_value"], mu["our_value"]) == (1.0, 0.3)


def test_the_recovery_claim_needs_the_spacing_to_shrink_below_a_tenth_of_rho():
    assert _row(_table(), "spacing error at t = 260 s")["verdict"] == "matches"
    checks = copy.deepcopy(_checks())
    checks["spacing_error_m"]["260"]["9"] = (
        0.5  # larger than at 175 s (0.31 m): it has not closed up
    )
    assert _row(_table(checks=checks), "spacing error at t = 260 s")["verdict"] == "differs"
    checks["spacing_error_m"]["260"]["9"] = 0.2  # shrank, but still 20 % of ρ*
    assert _row(_table(checks=checks), "spacing error at t = 260 s")["verdict"] == "differs"


def test_the_re_links_after_recovery_match_fig_7():
    rows = _table()
    assert _row(rows, "vehicle 3 follows")["verdict"] == "matches"
    checks = _checks()
    checks["links_at_end"]["7"] = [4]
    assert _row(_table(checks=checks), "vehicle 7 follows")["verdict"] == "differs"


def test_thresholds_are_compared_per_group_of_the_papers_watchers():
    rows = _table()
    row = _row(rows, "J_th of watchers 6, 7")
    assert (row["paper_value"], row["our_value"], row["difference"]) == (0.125, 0.1697, "+0.045 m")


def test_markdown_has_one_table_per_group_and_escapes_pipes():
    rows = _table()
    rows[0] = dict(rows[0], note="a | b")
    text = table_markdown(rows)
    groups = list(dict.fromkeys(r["group"] for r in rows))
    assert [line[3:] for line in text.splitlines() if line.startswith("## ")] == groups
    assert "a \\| b" in text
    body = [line for line in text.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(body) == len(rows) + len(groups)  # each row and each group's header


def test_the_report_draws_every_verdict_the_table_gives():
    from formation_dfd.report import html

    assert set(html.VERDICTS) == set(VERDICTS)
