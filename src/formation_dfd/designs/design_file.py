"""``design.json``: a design written, read back exactly, and exported to MATLAB.

The top level holds what a detector needs (issue 6, item 7): ``gamma`` and ``filter`` =
``{"x": {A_F, B_F, C_F}, "y": {...}}`` as lists of rows (the followers' chosen design), then
``designs`` (each class of watched vehicle: ``followers``, ``leader``) with every number of the
design, ``studies`` (Prop. 1 as printed, the printed matrices), the solver and the software.

Floats go through JSON as Python's shortest round-trip repr, so a design loads back bit for bit.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from formation_dfd.errors import DesignError

__all__ = ["DESIGN_FILE", "LoadedDesign", "export_mat", "load_design", "to_json"]

DESIGN_FILE = "design.json"


def _finite(obj: Any) -> Any:
    """The document with non-finite floats as None (JSON has no NaN or Infinity)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _finite(obj.tolist())
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


def to_json(document: dict[str, Any]) -> str:
    """The document as strict JSON text (non-finite numbers become null)."""
    return json.dumps(_finite(document), indent=1, allow_nan=False) + "\n"


@dataclass(frozen=True, eq=False)
class LoadedDesign:
    """A design read from ``design.json``: per class of watched vehicle, its observer."""

    path: Path
    gamma: float
    tau_f: float
    observers: dict[str, Any]  # "followers", "leader" -> detection.team.ObserverDesign
    document: dict[str, Any]
    # class -> (ω* rad/s, ξ*), the model the watcher inverts
    nominals: dict[str, tuple[float, float]] = field(default_factory=dict)
    # class -> J_th (m) of Eqs. (24)-(27): corner rms + noise quantile (docs/detection.md)
    analytic_thresholds: dict[str, float] = field(default_factory=dict)


def _matrix(rows: Any, shape: tuple[int, int], where: str) -> np.ndarray:
    try:
        arr = np.array(rows, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DesignError(f"{where} is not a matrix of numbers") from exc
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise DesignError(f"{where} must be a finite {shape[0]}x{shape[1]} matrix")
    return arr


def load_design(path: str | Path) -> LoadedDesign:
    """Read a ``design.json`` (or the folder holding one); the matrices are exactly as saved.

    Parameters
    ----------
    path : path
        A ``design.json`` written by ``formation-dfd design --out DIR`` (or
        :func:`formation_dfd.design`), or its folder.

    Returns
    -------
    LoadedDesign
        Per class of watched vehicle (``"followers"``, ``"leader"``) the observer of Eq. (13)
        (``A_F``, ``B_F``, ``C_F`` of Prop. 1), the nominal (ω* rad/s, ξ*) of Eq. (1), the
        analytic threshold J_th (m) of Eqs. (24)-(27); γ and τ_f (s).

    Raises
    ------
    DesignError
        No such file, not JSON, not a formation-dfd design, or a matrix of the wrong shape.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> from formation_dfd.designs.design_file import PACKAGED_DESIGN
    >>> design = fd.load_design(PACKAGED_DESIGN)
    >>> sorted(design.observers), design.tau_f
    (['followers', 'followers_type2', 'leader'], 5.0)
    >>> design.observers["followers"].a_f.shape
    (2, 2)
    """
    from formation_dfd.onboard.observer import ObserverDesign

    p = Path(path)
    if p.is_dir():
        p = p / DESIGN_FILE
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise DesignError(f"no design file at {p}; run formation-dfd design --out DIR") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DesignError(f"{p} is not a readable design.json ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != "formation-dfd design 1":
        raise DesignError(f"{p} is not a formation-dfd design file (no format 1 marker)")
    tau_f = float(doc.get("tau_f_s", 5.0))
    observers = {}
    nominals: dict[str, tuple[float, float]] = {}
    analytic: dict[str, float] = {}
    for label, d in (doc.get("designs") or {}).items():
        omega_xi = (d.get("polytope") or {}).get("nominal_omega_xi")
        if not (isinstance(omega_xi, list) and len(omega_xi) == 2):
            raise DesignError(f"{p}: designs.{label}.polytope.nominal_omega_xi is missing")
        nominals[label] = (float(omega_xi[0]), float(omega_xi[1]))
        required = (d.get("residue") or {}).get("required_threshold")
        analytic[label] = math.inf if required is None else float(required)
        chosen = d.get(d.get("chosen", "conditioned")) or d.get("optimal")
        f = chosen["filter"]
        where = f"{p}: designs.{label}.filter"
        observers[label] = ObserverDesign(
            name=f"{label} ({d.get('chosen')}, {p.name})",
            a_f=_matrix(f["A_F"], (2, 2), f"{where}.A_F"),
            b_f=_matrix(f["B_F"], (2, 1), f"{where}.B_F"),
            c_f=_matrix(f["C_F"], (1, 2), f"{where}.C_F"),
            tau_f=tau_f,
            input_filter=(d.get("settings") or {}).get("input_filter", "type-1"),
        )
    if "followers" not in observers:
        raise DesignError(f"{p} has no followers' design")
    return LoadedDesign(
        path=p,
        gamma=float(doc["gamma"]),
        tau_f=tau_f,
        observers=observers,
        document=doc,
        nominals=nominals,
        analytic_thresholds=analytic,
    )


PACKAGED_DESIGN = Path(__file__).resolve().parents[1] / "data" / "design_paper.json"
"""``formation-dfd design`` on the paper's polytopes, shipped so that a run need not design
(regenerate: ``python3 scripts/packaged_design.py``)."""


def export_mat(document: dict[str, Any], path: str | Path) -> None:
    """The designs' matrices as a MATLAB .mat file (scipy.io.savemat, MATLAB 5 format).

    Variables ``<class>_<which>_A_F`` etc. (class followers/leader, which optimal/conditioned),
    ``<class>_gamma_<which>``, ``<class>_polytope_vertices`` (ω², 2ξω) and ``tau_f``.
    """
    from scipy.io import savemat

    out: dict[str, Any] = {"tau_f": float(document["tau_f_s"]), "gamma": document["gamma"]}
    for label, d in document["designs"].items():
        for which in ("optimal", "conditioned"):
            sol = d.get(which)
            if not sol:
                continue
            for key in ("A_F", "B_F", "C_F"):
                out[f"{label}_{which}_{key}"] = np.array(sol["filter"][key], dtype=float)
            out[f"{label}_gamma_{which}"] = float(sol["gamma"])
        out[f"{label}_polytope_vertices"] = np.array(
            d["polytope"]["vertices_stiffness_damping"], dtype=float
        )
    savemat(str(path), out, do_compression=False, oned_as="column")
