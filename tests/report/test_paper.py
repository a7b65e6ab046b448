"""``formation-dfd paper`` end to end: the real chain, its folders, its table, its report.

The chain runs once for the module (about a minute cold on the development machine: the
identification's 14 runs and fits, the design's LMIs, the experiment), then once more, when
every stage must be reused. The table is checked against the files the stages wrote, read
here on their own; the report is opened in a real headless Chromium.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from formation_dfd.report.paper import reproduce_paper
from formation_dfd.report.stages import FIGURES

pytestmark = pytest.mark.slow  # the whole chain: identification, design, experiment, report

SCREENSHOT = Path("/tmp/paper-report-screenshot.png")


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "paper"
    lines: list[str] = []
    first = reproduce_paper(out, progress=lines.append)
    second = reproduce_paper(out)
    return out, first, second, lines


def _json(path: Path):
    return json.loads(path.read_text("utf-8"))


def test_every_stage_is_built_then_reused(chain):
    _, first, second, lines = chain
    names = ["identification", "design", "first-order", "experiment", "figures", "table", "report"]
    assert list(first) == names
    assert {o.status for o in first.values()} == {"built"}
    assert {o.status for o in second.values()} == {"cached"}
    assert [o.key for o in first.values()] == [o.key for o in second.values()]
    # one line as each stage starts and one as it ends, numbered
    assert len(lines) == 2 * len(names)
    assert lines[0].startswith("[1/7] identification: ") and lines[-1].startswith("[7/7] report")


def test_each_stage_folder_is_whole(chain):
    out = chain[0]
    expected = {
        "identification": ["identification.json", "identification.png"],
        "design": ["design.json", "design.mat", "singular_values.svg", "gamma_mu.svg"],
        "first-order": ["first_order.json", "fig3_first_order.png", "fig3_first_order.svg"],
        "experiment": [
            "run/summary.json",
            "run/traces.nc",
            "checks.json",
            "animation.json",
            "figures/fig4_leader_path.svg",
            "figures/fig6_y.png",
        ],
        "figures": ["index.json"] + [f"{f[0]}.png" for f in FIGURES],
        "table": ["table.json", "table.md"],
        "report": ["report.html"],
    }
    for stage, files in expected.items():
        assert (out / stage / "stamp.json").is_file(), stage
        for f in files:
            assert (out / stage / f).is_file(), f"{stage}/{f}"
    assert (out / "report.html").read_bytes() == (out / "report" / "report.html").read_bytes()
    # no staging folder or temporary file left behind
    assert not [p.name for p in out.rglob(".*tmp*")]


def test_the_experiment_flies_the_design_of_the_design_stage(chain):
    out = chain[0]
    scenario = _json(out / "experiment" / "run" / "scenario.json")
    assert Path(scenario["detection"]["design"]) == out / "design"
    design = _json(out / "design" / "design.json")
    checks = _json(out / "experiment" / "checks.json")
    fol = design["designs"]["followers"]["residue"]["required_threshold"]
    lead = design["designs"]["leader"]["residue"]["required_threshold"]
    # paper flies the GLR's calibrated thresholds (the packaged file, for these same
    # observers); the paper's chain beside it, the design's own Eqs. (24)-(27) figures
    from formation_dfd.designs.thresholds_file import PACKAGED_GLR_THRESHOLDS, load_threshold_file

    calibrated = load_threshold_file(PACKAGED_GLR_THRESHOLDS)
    assert checks["thresholds_m"]["3"] == calibrated[(3, 2)]
    assert checks["thresholds_m"]["2"] == calibrated[(2, 1)]
    original = checks["paper_chain"]["thresholds_m"]
    assert original["3"] == pytest.approx(fol, rel=1e-12)
    assert original["2"] == pytest.approx(lead, rel=1e-12)


def test_the_table_quotes_what_the_stages_wrote(chain):
    out = chain[0]
    rows = {r["quantity"]: r for r in _json(out / "table" / "table.json")}
    detection = _json(out / "experiment" / "run" / "summary.json")["detection"]["detections"]
    for v in ("2", "6"):
        row = rows[f"delay of the detection of vehicle {v}'s hardover"]
        assert row["our_value"] == detection[v]["delay_s"]
        assert row["verdict"] == "better"  # 0.8 s against the paper's 4 s and 9 s
    design = _json(out / "design" / "design.json")
    printed = design["studies"]["prop1_as_printed_mu1"]
    assert (
        rows["γ, Prop. 1 as printed, paper's box, μ = 1"]["our_value"]
        == (printed[printed["chosen"]]["gamma"])
    )
    cases = _json(out / "identification" / "identification.json")["cases"]
    # the printed law is the paper's setting: every vehicle fits, ideal or noisy (the plan
    # runs with the target input hit their bound by design, decision I3)
    for case in ("printed_ideal", "printed_noisy", "plan_equivalent_noisy"):
        assert not [f["vehicle"] for f in cases[case]["vehicles"] if f["at_bound"]], case
    ident = cases["printed_ideal"]
    omega4 = next(f["omega"] for f in ident["vehicles"] if f["vehicle"] == 4)
    assert rows["ω of vehicle 4"]["our_value"] == omega4
    assert rows["false alarms at the corner (healthy watchers, 95–110 s)"]["verdict"] == "matches"
    markdown = (out / "table" / "table.md").read_text("utf-8")
    groups = {r["group"] for r in rows.values()}
    assert markdown.count("\n| ") == len(rows) + 2 * len(groups)  # rows, header and rule


def test_the_report_opens_in_chromium_whole(chain, open_in_chromium):
    out = chain[0]
    index = _json(out / "figures" / "index.json")
    rows = _json(out / "table" / "table.json")
    animation = _json(out / "experiment" / "animation.json")
    with open_in_chromium(out / "report.html") as (page, messages, errors, outside):
        assert errors == [] and outside == []
        assert [m for m in messages if m[0] == "error"] == []
        widths = page.evaluate(
            "Array.from(document.images).map(i => i.complete ? i.naturalWidth : 0)"
        )
        assert len(widths) == len(index) and all(w > 0 for w in widths)
        assert page.locator("table.compare tr.row").count() == len(rows)
        n = page.evaluate("formationReport.nFrames")
        assert n == animation["n_frames"] == 601  # 300 s at 2 Hz
        page.evaluate("formationReport.setFrame(0)")
        start = page.evaluate("formationReport.vehiclePosition(1)")
        page.evaluate(f"formationReport.setFrame({n - 1})")
        end = page.evaluate("formationReport.vehiclePosition(1)")
        assert start != end
        # after the recovery, 3 follows 1 and 7 follows 5 in the drawn links
        links = page.evaluate("formationReport.links()")
        assert [3, 1] in links and [7, 5] in links and [3, 2] not in links
        page.evaluate("document.getElementById('animation').scrollIntoView()")
        page.evaluate("formationReport.setFrame(330)")  # t = 165 s: after the re-links
        shot = out.parent / "paper-report.png"
        page.screenshot(path=str(shot))
        shutil.copyfile(shot, SCREENSHOT)


def test_with_rules_the_report_shows_each_rules_delays_beside_the_chain(
    chain, tmp_path, monkeypatch
):
    """``paper --rules`` on a built chain: the paper's stages are reused, the rules stage is
    built (a short comparison here: 70 s runs, 20 + 3 + 2 of them), and its figures and one
    row per rule reach the table and the report, quoting what the stage wrote."""
    from formation_dfd.campaigns.rule_comparison import RuleComparisonSettings
    from formation_dfd.report import stages
    from formation_dfd.scenarios import load_scenario
    from formation_dfd.scenarios.annotated_toml import scenario_to_toml

    short = tmp_path / "short.toml"
    scenario = load_scenario("paper").override(duration=70.0, faults=[])
    short.write_text(scenario_to_toml(scenario))
    settings = RuleComparisonSettings(
        scenario=str(short),
        calibration_runs=20,
        validation_runs=3,
        faulty_runs=2,
        kinds=("hardover",),
        armed_s=20.0,
        fault_window_s=(40.0, 55.0),
    )
    monkeypatch.setattr(stages, "_rules_settings", lambda: settings)
    out = tmp_path / "paper"
    shutil.copytree(chain[0], out)
    outcomes = reproduce_paper(out, rules=True)
    assert list(outcomes) == [
        "identification",
        "design",
        "first-order",
        "experiment",
        "rules",
        "figures",
        "table",
        "report",
    ]
    assert [o.status for o in outcomes.values()][:4] == ["cached"] * 4
    assert outcomes["rules"].status == "built"
    rules = _json(out / "rules" / "rules.json")
    index = {e["id"] for e in _json(out / "figures" / "index.json")}
    assert {"rules_roc", "rules_delays"} <= index
    rows = [r for r in _json(out / "table" / "table.json") if r["group"].startswith("evaluation")]
    assert [r["quantity"].split(":")[0] for r in rows] == [
        "rms window (the paper's rule, Sec. III.C)",
        "CUSUM of the residue's energy",
        "GLR of a step in acceleration",
    ]
    for row, (rule, d) in zip(rows, rules["rules"].items(), strict=True):
        assert row["our_value"] == d["delay"]["hardover"]["median_s"], rule
    html = (out / "report.html").read_text("utf-8")
    assert 'id="fig-rules_roc"' in html and "GLR of a step in acceleration" in html
