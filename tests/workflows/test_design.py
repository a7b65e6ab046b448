"""``formation-dfd design``: the shipped designs are certified, load back exactly, and bad
input ends in one line with nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest

from formation_dfd.cli import main
from formation_dfd.designs.design_file import load_design
from formation_dfd.detection import team
from formation_dfd.detection.model import AxisModel


@pytest.fixture(scope="module")
def design_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("design") / "paper"
    assert main(["design", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def document(design_dir: Path) -> dict:
    return json.loads((design_dir / "design.json").read_text(encoding="utf-8"))


@pytest.mark.slow
def test_folder_holds_the_document_the_matrices_and_figures(design_dir: Path) -> None:
    names = {p.name for p in design_dir.iterdir()}
    for name in (
        "design.json",
        "design.mat",
        "singular_values.png",
        "gamma_mu.png",
        "fault_step.png",
    ):
        assert name in names
    assert (design_dir / "fault_step.png").stat().st_size > 10_000


@pytest.mark.slow
def test_top_level_gamma_and_filter_per_axis(document: dict) -> None:
    chosen = document["designs"]["followers"]["conditioned"]
    assert document["gamma"] == chosen["gamma"]
    for axis in ("x", "y"):
        f = document["filter"][axis]
        assert np.shape(f["A_F"]) == (2, 2)
        assert np.shape(f["B_F"]) == (2, 1)
        assert np.shape(f["C_F"]) == (1, 2)


@pytest.mark.slow
@pytest.mark.parametrize("label", ["followers", "leader", "followers_type2"])
def test_every_shipped_design_is_certified(document: dict, label: str) -> None:
    d = document["designs"][label]
    for which in ("optimal", "conditioned"):
        cert = d[which]["certificate"]
        assert cert["passed"], cert["failures"]
        assert cert["hinf"]["grid_points"] == 400  # the 20 x 20 grid of the (ω², 2ξω) box
        assert cert["hinf"]["grid_max"] <= d[which]["gamma"] * (1 + 1e-6)
        assert max(cert["lmi"]["max_eigenvalue_per_vertex"]) < -1e-8
    # conditioning buys LMI margin (measured: 1e-7 -> 9e-4 followers, 5e-4 leader) for 5 % of γ;
    # at the selection's moderate μ the gains barely move (7.7 -> 8.1, 18.1 -> 21.8)
    assert d["conditioned"]["gamma"] == pytest.approx(1.05 * d["optimal"]["gamma"], rel=1e-12)
    assert d["conditioned"]["margin"] > 1000 * d["optimal"]["margin"]
    assert d["conditioned"]["gain_norm"] < 1.3 * d["optimal"]["gain_norm"]
    assert d["conditioned"]["observer_decay_rate_per_s"] > 0.0
    # the robust γ is no better than the best at any single vertex
    lower = max(cert["lower_bound"]["per_vertex"])
    assert d["optimal"]["gamma"] >= lower * (1 - 1e-4)
    # at the loop's 10 ms step the norm stays within 1 % of the continuous one (sampling at
    # 100 Hz a system whose fastest pole is 30-75 rad/s: measured 0.004-0.04 %)
    disc = d["discretised"]
    assert disc["max"] == pytest.approx(disc["continuous_vertex_max"], rel=0.01)
    assert disc["max_pole_modulus"] < 1.0


@pytest.mark.slow
def test_conditioning_tames_the_gamma_optimal_design(document: dict) -> None:
    # the γ-optimal design leans on its measurement with gains of ~850 and a pole at -594 rad/s;
    # 5 % of γ buys gains of ~33 (issue 6, item 5)
    study = document["studies"]["gamma_optimal"]
    # with its μ search the slack LMI is at least as good as the quadratic one (within 1e-4:
    # the search stops at μ = 1e4, where the two differ by O(1/μ))
    assert study["slack_at_least_as_good"]
    assert study["optimal"]["certificate"]["passed"]
    assert study["conditioned"]["certificate"]["passed"]
    assert study["conditioned"]["gain_norm"] < 0.1 * study["optimal"]["gain_norm"]


@pytest.mark.slow
def test_fault_sensitive_selection_beats_the_gamma_optimal_design(document: dict) -> None:
    # decision S6: the selection's D_min (threshold at the fault-free worst rms) against the
    # γ-optimal design's and a hand-tuned Luenberger L = (3, 2), computed here
    from formation_dfd.detection.residue import residue_figures

    chosen = document["designs"]["followers"]["residue"]["required_fault_bound"]
    gamma_opt = document["studies"]["gamma_optimal"]["residue"]["required_fault_bound"]
    assert chosen < 0.8 * gamma_opt  # measured 2.21 against 3.93
    hand_tuned = residue_figures(team.luenberger_design((3.0, 2.0))).required_fault_bound
    assert chosen < 0.9 * hand_tuned  # measured 2.21 against 2.85
    cands = document["designs"]["followers"]["selection"]["candidates"]
    assert chosen <= min(c["required_fault_bound_m_s2"] for c in cands) * 1.05
    # the type-2 input filter removes the cruise bias and lowers D_min further (measured 1.77)
    t2 = document["designs"]["followers_type2"]["residue"]
    assert abs(t2["cruise_bias_max"]) < 1e-9
    assert t2["required_fault_bound"] < chosen


@pytest.mark.slow
def test_design_loads_back_bit_for_bit(design_dir: Path, document: dict) -> None:
    loaded = load_design(design_dir)
    for label, obs in loaded.observers.items():
        f = document["designs"][label]["conditioned"]["filter"]
        assert np.array_equal(obs.a_f, np.array(f["A_F"]))
        assert np.array_equal(obs.b_f, np.array(f["B_F"]))
        assert np.array_equal(obs.c_f, np.array(f["C_F"]))
        assert [[float(v) for v in row] for row in obs.a_f.tolist()] == f["A_F"]


@pytest.mark.slow
def test_mat_export_matches_the_document(design_dir: Path, document: dict) -> None:
    from scipy.io import loadmat

    mat = loadmat(design_dir / "design.mat")
    f = document["designs"]["followers"]["conditioned"]["filter"]
    assert np.array_equal(mat["followers_conditioned_A_F"], np.array(f["A_F"]))
    assert mat["gamma"].item() == document["gamma"]


@pytest.mark.slow
def test_structured_design_has_no_steady_state_bias(design_dir: Path) -> None:
    # notes item 3: a constant position of the watched vehicle must not show in the residue;
    # computed by team.input_transfer (an independent builder) on the loaded matrices
    loaded = load_design(design_dir)
    for label, obs in loaded.observers.items():
        poly = loaded.document["designs"][label]["polytope"]
        nominal = AxisModel(*poly["nominal_omega_xi"])
        for k, c in poly["vertices_stiffness_damping"]:
            omega = np.sqrt(k)
            h2 = team.input_transfer(obs, AxisModel(omega, c / (2 * omega)), nominal)
            assert abs(float(np.squeeze(control.dcgain(h2)))) < 1e-10


@pytest.mark.slow
def test_studies_report_prop1_as_printed_and_the_printed_matrices(document: dict) -> None:
    studies = document["studies"]
    # Prop. 1 as printed: its optimum is not attained; the solver's last iterate is refused
    printed = studies["prop1_as_printed"]["optimal"]
    assert printed["gamma"] < 0.01
    assert not printed["certificate"]["passed"]
    readings = studies["printed_matrices"]["readings"]
    assert readings["r = x + c_F q̂"]["exact"]["hinf_max_over_vertices"] == pytest.approx(
        0.758, abs=1e-3
    )


def _one_line_exit_2(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    errors = [line for line in err.splitlines() if ": error:" in line]
    assert len(errors) == 1, err  # progress lines may precede it; one error, last
    assert err.strip().splitlines()[-1] == errors[0]
    assert errors[0].startswith("formation-dfd design: error:")
    return errors[0]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--noise", "nan"], "--noise"),
        (["--noise", "-1"], "--noise"),
        (["--mu", "0"], "--mu"),
        (["--polytope", "no_such_file.toml"], "does not exist"),
    ],
)
def test_bad_options_end_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    out = tmp_path / "out"
    line = _one_line_exit_2(capsys, ["design", *extra, "--out", str(out)])
    assert message in line
    assert not out.exists()


def test_a_solver_failure_ends_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # μ = 1e-3 is outside the range where Clarabel solves this problem (it fails below 0.1)
    out = tmp_path / "out"
    poly = tmp_path / "p.toml"
    poly.write_text("omega = [0.3, 0.4]\nxi = [0.8, 0.9]\n")
    line = _one_line_exit_2(
        capsys, ["design", "--polytope", str(poly), "--mu", "0.001", "--out", str(out)]
    )
    assert "mu" in line
    assert not out.exists()


def test_a_foreign_folder_is_refused_before_designing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    line = _one_line_exit_2(capsys, ["design", "--out", str(out)])
    assert "choose a new or empty folder" in line
    assert (out / "notes.txt").read_text() == "mine"
