"""The design of the detectors' observers (Prop. 1) as a job: designed, certified, written.

:func:`design` is what ``formation-dfd design`` calls (:func:`design_plant` for a user's
polytopic plant); :func:`formation_dfd.synthesis.report.run_design` does the computation.
Output folder::

    DIR/design.json          γ, the filter per axis, every design, certificate and residue figure
    DIR/design.mat           the matrices for MATLAB (scipy.io.savemat)
    DIR/singular_values.png  σ_max of the error system over the polytope against γ
    DIR/gamma_mu.png         γ(μ) of the slack LMI, the quadratic LMI's γ, the paper's 0.8
    DIR/fault_step.png       the residue's response to a unit acceleration fault, G(s) of Eq. (19)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from formation_dfd.errors import CommandFailed, DesignError
from formation_dfd.results.folder import OutputFolderError, check_replaceable, staged_folder

if TYPE_CHECKING:
    from formation_dfd.synthesis.report import DesignRun

__all__ = [
    "design",
    "design_plant",
    "format_summary",
    "plant_summary",
    "polytope_source",
    "write_design",
]

WRITER = "formation-dfd design"


def design(
    polytope: str | Path = "paper",
    *,
    noise: float | None = None,
    mu: float | None = None,
    structure: Literal["luenberger", "free"] = "luenberger",
    formulation: Literal["exact", "paper"] = "exact",
    input_filter: Literal["type-1", "type-2"] = "type-1",
    out: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> DesignRun:
    """Design and certify the detectors' observers over a polytope of Eq. (1) (Prop. 1).

    Parameters
    ----------
    polytope : str or path
        ``"paper"`` (Sec. IV's box), ``"identified"`` (our fleet's box), a TOML file
        (``omega = [min, max], xi = [min, max]`` or ``vertices``), or a folder written by
        ``formation-dfd identify --telemetry ... --out DIR`` (its ``polytope.toml``: the box
        identified from flight logs).
    noise : float, optional
        σ_n of the measured position in the disturbance w, m. With ``mu`` unset too, σ_n and μ
        are chosen for the largest fault-to-disturbance gap (docs/design.md, S6).
    mu : float, optional
        Fixed μ > 0 of the slack LMI (App. B).
    structure, formulation, input_filter : str
        See :class:`formation_dfd.synthesis.design.DesignSettings`.
    out : path, optional
        Write ``design.json``, ``design.mat`` and the figures there, whole or not at all.
    progress : callable, optional
        Called with one line per step.

    Returns
    -------
    DesignRun
        Its ``document`` is ``design.json``'s: per class of watched vehicle (followers,
        leader), the observer of Eq. (13) (``A_F``, ``B_F``, ``C_F``), γ (the certified bound
        on the L2 gain from the disturbance w to the residue) and the certificate; beside it
        the syntheses behind the figures (:class:`formation_dfd.synthesis.report.DesignRun`).

    Raises
    ------
    DesignError
        A bad option, an infeasible LMI, a solver failure or a failed certificate.
    OutputFolderError
        ``out`` holds something this command did not write.
    CommandFailed
        ``out`` could not be written (nothing is left behind).

    Examples
    --------
    The paper's design solves a family of LMIs (about a minute); options are checked first:

    >>> import formation_dfd as fd
    >>> run = fd.design("paper", out="design")  # doctest: +SKIP
    >>> fd.design("paper", noise=-1.0)
    Traceback (most recent call last):
    ...
    formation_dfd.errors.DesignError: --noise: must be a finite number in [0, 1e6) (got -1.0)
    """
    from formation_dfd.synthesis.design import DesignSettings
    from formation_dfd.synthesis.report import run_design

    for name, v in (("noise", noise), ("mu", mu)):
        if v is not None and not (math.isfinite(v) and 0.0 <= v < 1e6):
            raise DesignError(f"--{name}: must be a finite number in [0, 1e6) (got {v!r})")
    if mu is not None and mu <= 0.0:
        raise DesignError("--mu: must be > 0")
    polytope = polytope_source(polytope)
    if out is not None:
        check_replaceable(out, "design.json", WRITER)
    settings = DesignSettings(
        structure=structure, formulation=formulation, input_filter=input_filter
    )
    # σ_n and μ given: that design; otherwise chosen by fault sensitivity (decision S6)
    select = noise is None and mu is None
    if noise is not None:
        settings = replace(settings, noise=noise)
    if mu is not None:
        settings = replace(settings, mu=mu)
    run = run_design(polytope, settings, select=select, progress=progress)
    if out is not None:
        if progress is not None:
            progress("writing")
        try:
            with staged_folder(out, "design.json", WRITER) as tmp:
                write_design(run, tmp)
        except OutputFolderError:
            raise
        except OSError as exc:
            raise CommandFailed(f"could not write {out}: {exc.strerror or exc}") from None
    return run


def polytope_source(polytope: str | Path) -> str:
    """``polytope`` as :func:`formation_dfd.synthesis.report.run_design` takes it: a folder of
    ``identify --telemetry`` becomes its ``polytope.toml``; anything else is passed on."""
    from formation_dfd.workflows.identify import POLYTOPE_NAME

    p = Path(polytope)
    if str(polytope) not in ("paper", "identified") and p.is_dir():
        if not (p / POLYTOPE_NAME).is_file():
            raise DesignError(
                f"--polytope: {p} holds no {POLYTOPE_NAME}; give a folder written by "
                "formation-dfd identify --telemetry ... --out DIR, a TOML file, paper or "
                "identified"
            )
        return str(p / POLYTOPE_NAME)
    return str(polytope)


def design_plant(
    plant: str | Path,
    *,
    out: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """A robust H∞ filter for any polytopic LTI plant (App. B), as ``design.json``'s document.

    Parameters
    ----------
    plant : path
        TOML file of ``[[vertex]]`` tables ``A B C D L`` (docs/design-plant.md), in any
        consistent units (A in 1/s).
    out : path, optional
        Write ``design.json`` there, whole or not at all.
    progress : callable, optional
        Called with one line per step.

    Returns
    -------
    dict
        The ``design.json`` document: the filter ``A_F``, ``B_F``, ``C_F`` of
        ``dx̂/dt = A_F x̂ + B_F y``, ``ẑ = C_F x̂``, and γ, the certified bound on the L2 gain
        from w to z − ẑ over the polytope (Prop. 1 and App. B's slack LMIs).

    Raises
    ------
    DesignError
        A bad file, an infeasible LMI or a failed certificate.
    OutputFolderError
        ``out`` holds something this command did not write.

    Examples
    --------
    A first-order plant dx/dt = −x + w₁ measured with noise 0.1 w₂, z = x:

    >>> from pathlib import Path
    >>> import formation_dfd as fd
    >>> _ = Path("plant.toml").write_text(
    ...     "[[vertex]]\\nA = [[-1.0]]\\nB = [[1.0, 0.0]]\\nC = [[1.0]]\\n"
    ...     "D = [[0.0, 0.1]]\\nL = [[1.0]]\\n"
    ... )
    >>> doc = fd.design_plant("plant.toml")
    >>> sorted(doc["filter"])[:3], round(doc["gamma"], 2)
    (['A_F', 'B_F', 'C_F'], 0.1)
    """
    from formation_dfd.designs.design_file import to_json
    from formation_dfd.synthesis.report import run_plant_design

    if out is not None:
        check_replaceable(out, "design.json", WRITER)
    doc = run_plant_design(str(plant), progress=progress)
    if out is not None:
        with staged_folder(out, "design.json", WRITER) as tmp:
            (tmp / "design.json").write_text(to_json(doc), encoding="utf-8")
    return doc


def write_design(run: DesignRun, folder: Path, *, svg: bool = False) -> None:
    """Write design.json, design.mat and the figures (PNG; also SVG with ``svg``) in folder."""
    from formation_dfd.designs.design_file import export_mat, to_json
    from formation_dfd.detection.model import AxisModel
    from formation_dfd.detection.team import fault_transfer, luenberger_design, paper_printed_design
    from formation_dfd.plots.design import plot_fault_step, plot_gamma_mu, plot_singular_values

    (folder / "design.json").write_text(to_json(run.document), encoding="utf-8")
    export_mat(run.document, folder / "design.mat")
    suffixes = (".png", ".svg") if svg else (".png",)
    for suffix in suffixes:
        plot_singular_values(run.designs, (folder / "singular_values").with_suffix(suffix))
    labels = {
        "gamma_optimal": "structured, σ_n = 0.05 m (γ-optimal study)",
        "prop1_with_noise": "Prop. 1 (A_F, B_F, C_F free), σ_n = 0.05 m",
        "prop1_as_printed": "Prop. 1 as printed (σ_n = 0)",
    }
    curves = {labels[k]: v for k, v in run.studies.items() if k in labels}
    marks = {
        f"{k}: chosen (σ_n = {v.settings.noise:g} m"
        + (", its own polytope)" if k == "leader" else ")"): (
            v.chosen.solution.mu,
            v.chosen.solution.gamma,
        )
        for k, v in run.designs.items()
    }
    for suffix in suffixes:
        plot_gamma_mu(curves, (folder / "gamma_mu").with_suffix(suffix), marks=marks)
    import control
    import numpy as np

    t = np.linspace(0.0, 30.0, 3001)
    responses = {}
    nominal = AxisModel(*run.designs["followers"].polytope.nominal)
    entries = [
        (
            f"{label}: our design (γ = {syn.chosen.solution.gamma:.3g})",
            syn.observer(),
        )
        for label, syn in run.designs.items()
        if label != "leader"
    ]
    entries += [
        ("printed matrices of Sec. IV", paper_printed_design()),
        ("luenberger L = (3, 2)", luenberger_design((3.0, 2.0), nominal)),
    ]
    for label, design in entries:
        resp = control.step_response(fault_transfer(design, nominal), t)
        responses[label] = (t, np.squeeze(resp.outputs))
    plot_fault_step(responses, folder / "fault_step.png", apart=("printed matrices of Sec. IV",))


def format_summary(doc: dict) -> str:
    """The design's headline for a reader: γ, μ, the matrices, the certificate, the residue."""
    lines = []
    for label, d in doc["designs"].items():
        chosen = d[d["chosen"]]
        opt = d["optimal"]
        cert = chosen["certificate"]
        f = chosen["filter"]
        lines.append(f"{label}: {d['polytope']['source']}")
        lines.append(
            f"  γ optimal {opt['gamma']:.5g} (slack, μ = {opt['mu']:g}); quadratic LMI "
            f"{_g(d['quadratic_gamma'])}; vertex lower bound "
            f"{max(v for v in cert['lower_bound']['per_vertex'] if v is not None):.5g}"
        )
        lines.append(
            f"  used: {d['chosen']}, γ = {chosen['gamma']:.5g}, LMI margin "
            f"{chosen['margin']:.3g}, gain norm {chosen['gain_norm']:.3g}, observer poles "
            + ", ".join(
                f"{re:.3g}{im:+.3g}j" if im else f"{re:.3g}" for re, im in chosen["observer_poles"]
            )
        )
        lines.append(f"  A_F = {_rows(f['A_F'])}  B_F = {_rows(f['B_F'])}  C_F = {_rows(f['C_F'])}")
        lines.append(
            f"  certificate: {'passed' if cert['passed'] else 'FAILED'}; max ||T||∞ over "
            f"{cert['hinf']['grid_points']} grid points {cert['hinf']['grid_max']:.5g} "
            f"< γ; rebuilt LMIs' largest eigenvalue "
            f"{max(cert['lmi']['max_eigenvalue_per_vertex']):.2g}; at 10 ms "
            f"||T||∞ = {d['discretised']['max']:.5g}"
        )
        res = d.get("residue") or {}
        if "cruise_bias" in res:
            lines.append(
                f"  residue: DC gain {res.get('reference_dc_gain', float('nan')):.2g}, cruise "
                f"bias at 1 m/s {res['cruise_bias']:.3g} m, Λ_G {res.get('lambda_g', 0):.3g}"
            )
        for fit, member in (d.get("membership") or {}).items():
            out = [
                f"{v} (ω by {100 * m['omega_miss_fraction']:.0f} %, ξ by "
                f"{100 * m['xi_miss_fraction']:.0f} % of the box)"
                for v, m in member["vehicles"].items()
                if not m["inside"]
            ]
            lines.append(
                f"  identified vehicles ({fit} fit): "
                + ("all inside" if not out else "outside: " + ", ".join(out))
            )
    return "\n".join(lines)


def _g(value: float | None) -> str:
    return "failed" if value is None else f"{value:.5g}"


def _rows(m: list) -> str:
    return "[" + "; ".join(" ".join(f"{v:.4g}" for v in row) for row in m) + "]"


def plant_summary(doc: dict[str, Any]) -> str:
    """A plant design's headline for a reader: γ, the bounds, the certificate, the matrices."""
    cert = doc["designs"]["conditioned"]["certificate"]
    lower = max(cert["lower_bound"]["per_vertex"])
    return (
        f"robust filter for {doc['plant']['file']} ({doc['plant']['vertices']} vertices): "
        f"γ = {doc['gamma']:.6g} (conditioned at 1.05 x {doc['designs']['optimal']['gamma']:.6g}; "
        f"slack {doc['slack_gamma']:.6g}, quadratic {_g(doc['quadratic_gamma'])}; vertex lower "
        f"bound {lower:.6g})\ncertificate: {'passed' if cert['passed'] else 'FAILED'}, max "
        f"||T||∞ over {cert['hinf']['grid_points']} points {cert['hinf']['grid_max']:.6g}\n"
        f"A_F = {_rows(doc['filter']['A_F'])}\nB_F = {_rows(doc['filter']['B_F'])}\n"
        f"C_F = {_rows(doc['filter']['C_F'])}"
    )
