"""``thresholds.json``: the calibrated thresholds a scenario names in ``detection.thresholds``.

Written by ``formation-dfd thresholds`` (:mod:`formation_dfd.workflows.thresholds`); marked by
:data:`THRESHOLDS_FORMAT`; per pair ``watcher``, ``watched`` (1-based ids) and
``threshold_m``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from formation_dfd.errors import ScenarioError

__all__ = [
    "PACKAGED_FILES",
    "PACKAGED_GLR_THRESHOLDS",
    "PACKAGED_THRESHOLDS",
    "THRESHOLDS_FORMAT",
    "check_calibrated_settings",
    "load_threshold_document",
    "load_threshold_file",
    "peak_settings",
]
THRESHOLDS_FORMAT = "formation-dfd thresholds 1"
PACKAGED_THRESHOLDS = Path(__file__).resolve().parents[1] / "data" / "thresholds_paper.json"
# The same calibration for the GLR evaluation (detection.evaluation = "glr").
PACKAGED_GLR_THRESHOLDS = PACKAGED_THRESHOLDS.with_name("thresholds_paper_glr.json")
# detection.thresholds names of the packaged files.
PACKAGED_FILES = {"calibrated": PACKAGED_THRESHOLDS, "calibrated-glr": PACKAGED_GLR_THRESHOLDS}
"""``detection.thresholds = "calibrated"``: the packaged design's thresholds, calibrated by
``formation-dfd thresholds paper --rule run-gumbel --false-alarm-rate 0.001`` (see the file)."""


def _read(p: Path) -> dict:
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScenarioError(
            f"detection.thresholds: {p} is not a readable JSON file ({exc})"
        ) from None
    if not isinstance(doc, dict) or doc.get("format") != THRESHOLDS_FORMAT:
        raise ScenarioError(
            f"detection.thresholds: {p} is not a thresholds file (no {THRESHOLDS_FORMAT!r} "
            "marker); write one with formation-dfd thresholds SCENARIO --out DIR"
        )
    return doc


def load_threshold_document(path: str | Path) -> dict:
    """The whole thresholds file, checked for its marker (a telemetry calibration adds the
    plan channel's thresholds under ``plan``, m/s).

    Raises
    ------
    ScenarioError
        Not a readable thresholds file.
    """
    return _read(Path(path))


def peak_settings(detection: Any, over: str = "the run") -> dict[str, Any]:
    """A thresholds file's ``peak`` section: what its J_th are levels of (``detection``'s
    evaluation, window τ and GPS release τ_r, s, and the GLR's horizon, s, when it evaluates
    by the GLR), which :func:`check_calibrated_settings` holds a scenario to. ``over``: the
    span of one peak ("the run", "a block").

    Examples
    --------
    >>> import formation_dfd as fd
    >>> peak_settings(fd.load_scenario("paper").detection)["evaluation"]
    'glr'
    """
    return {
        "what": f"max over {over} of max(rms r_x, rms r_y) once the detector may alarm"
        if detection.evaluation == "rms"
        else f"max over {over} of the GLR's G once the detector may alarm",
        "evaluation": detection.evaluation,
        "window_s": detection.window,
        "gps_release_s": detection.gps_release,
        **({"glr_horizon_s": detection.glr_horizon} if detection.evaluation == "glr" else {}),
    }


def check_calibrated_settings(
    path: str | Path,
    window: float,
    gps_release: float,
    evaluation: str = "rms",
    glr_horizon: float = 1.0,
) -> None:
    """Refuse a thresholds file calibrated on residues of another kind than the scenario's.

    A J_th is also a level of one evaluation: the rms window's rms or the GLR's G
    (``detection.evaluation``; a file without ``peak.evaluation`` was calibrated on the rms),
    and the GLR's level depends on how far back it looks (``detection.glr_horizon``, s).

    A J_th is a level of the windowed rms of one residue: the rms window τ (s) and the release
    time τ_r of the own GPS corrections (s, ``detection.gps_release``) change that residue's
    fault-free level, so a file calibrated with other values would set the false-alarm rate
    at random. A file written before the release existed (``peak.window_s`` without
    ``peak.gps_release_s``) was calibrated on the navigation estimate itself (τ_r = 0); a file
    without a ``peak`` section (made by hand) states no settings and is not checked.

    Raises
    ------
    ScenarioError
        Naming the file, both settings and the command that calibrates for the scenario.
    """
    p = Path(path)
    peak = _read(p).get("peak")
    if not isinstance(peak, dict):
        return
    said_evaluation = str(peak.get("evaluation", "rms"))
    if said_evaluation != evaluation:
        raise ScenarioError(
            f"detection.thresholds: {p} holds levels of the {said_evaluation!r} evaluation; this "
            f"scenario evaluates by {evaluation!r}: calibrate for it (formation-dfd thresholds "
            "SCENARIO --out DIR, or thresholds --telemetry ... for flight logs) or set "
            "detection.evaluation back"
        )
    calibrated = {
        "window": float(peak.get("window_s", window)),
        "gps_release": float(peak.get("gps_release_s", 0.0)),
    }
    flown = {"window": float(window), "gps_release": float(gps_release)}
    if evaluation == "glr":
        calibrated["glr_horizon"] = float(peak.get("glr_horizon_s", glr_horizon))
        flown["glr_horizon"] = float(glr_horizon)
    differ = [k for k in flown if not math.isclose(calibrated[k], flown[k], abs_tol=1e-12)]
    if differ:
        said = ", ".join(f"detection.{k} = {calibrated[k]:g} s" for k in differ)
        asked = ", ".join(f"{flown[k]:g} s" for k in differ)
        raise ScenarioError(
            f"detection.thresholds: {p} was calibrated with {said}; this scenario flies {asked}: "
            "calibrate for it (formation-dfd thresholds SCENARIO --out DIR) or set it back"
        )


def load_threshold_file(path: str | Path) -> dict[tuple[int, int], float]:
    """The calibrated J_th of a thresholds file, keyed by (watcher, watched), 1-based, m."""
    p = Path(path)
    doc = _read(p)
    out: dict[tuple[int, int], float] = {}
    for i, pair in enumerate(doc.get("pairs") or []):
        try:
            key = (int(pair["watcher"]), int(pair["watched"]))
            value = float(pair["threshold_m"])
        except (KeyError, TypeError, ValueError):
            raise ScenarioError(
                f"detection.thresholds: {p}: pairs[{i}] needs watcher, watched, threshold_m"
            ) from None
        if not (math.isfinite(value) and value > 0.0):
            raise ScenarioError(
                f"detection.thresholds: {p}: pairs[{i}].threshold_m = {value} is not > 0"
            )
        out[key] = value
    return out
