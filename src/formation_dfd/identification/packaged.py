"""The packaged fits the observer design starts from (``data/identified_<scenario>.json``).

:func:`identified_fleet` computes them (``scripts/identified_fleet.py`` regenerates the files),
:func:`load_identified` reads them.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, Literal, cast

from formation_dfd.identification.fleet import (
    GUIDANCE_LAWS,
    MODEL_INPUTS,
    ModelInput,
    averaged_fits,
    fault_free_runs,
    identify_fleet,
)
from formation_dfd.identification.polytope import (
    POLYTOPE_NOMINAL,
    POLYTOPE_SPREAD,
    in_polytope,
    polytope_miss,
)

if TYPE_CHECKING:
    pass


# ---------------------------------------------------------------------------- packaged fits
# The two identifications the design polytopes are built from (docs/identification.md, I3 and
# I4): guidance law flown and input of Eq. (1).
FIT_KINDS: dict[str, dict[str, str]] = {
    "printed-law": {"feedforward": "none", "model_input": "target"},
    "plan-law": {"feedforward": "plan", "model_input": "plan-equivalent"},
}
# Vehicle sets whose bounding boxes the packaged file reports: the followers (2–9), the paper's
# polytope set (2–8), and the leader, watched by vehicle 2 (and by 3 after a relink past 2).
BOX_VEHICLES: dict[str, tuple[int, ...]] = {
    "followers": tuple(range(2, 10)),
    "followers_2_8": tuple(range(2, 9)),
    "leader": (1,),
}
IDENTIFIED_FILE = "identified_{name}.json"


def identified_fleet(
    scenario_name: str = "paper",
    seeds: Sequence[int] = (0, 1, 2),
    *,
    ideal: bool = False,
    duration: float | None = None,
    fits: Sequence[str] = tuple(FIT_KINDS),
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """The payload of the packaged ``data/identified_<name>.json``: (ω, ξ) per vehicle per fit kind.

    Per fit kind of :data:`FIT_KINDS`, fault-free runs of the scenario (one per seed, the
    scenario's Table 1 sensor noise unless ``ideal``) flown with that kind's guidance law,
    each fitted over its whole duration with that kind's input of Eq. (1), the fits averaged
    over the seeds (as docs/identification.md, Sec. 3). Per vehicle: ω (rad/s), ξ, rmse (m),
    R²_track, R²_target, whether on a search bound, the per-seed values and the spread, and
    whether it lies in the box of Sec. IV (with the miss, :func:`polytope_miss`). Per kind
    also the bounding boxes of :data:`BOX_VEHICLES`.

    Parameters
    ----------
    scenario_name : str
        Built-in scenario name or TOML path.
    seeds : sequence of int
        One run per seed.
    ideal : bool
        Ideal sensors instead of the scenario's noise.
    duration : float, optional
        Shorten the runs, s (default: the scenario's duration).
    fits : sequence of str
        Fit kinds to compute (default: all of :data:`FIT_KINDS`).
    progress : callable, optional
        Called with one line of text per fit kind.

    Returns
    -------
    dict
        ``{"scenario", "fits": {kind: {"1": {...}, ...}}, "boxes", "paper_box", "settings",
        "version"}``.
    """
    from formation_dfd.scenarios import load_scenario
    from formation_dfd.versions import __version__

    unknown = [k for k in fits if k not in FIT_KINDS]
    if unknown:
        raise ValueError(f"unknown fit kind {unknown[0]!r}; known: {', '.join(FIT_KINDS)}")
    scenario = load_scenario(scenario_name)
    if duration is not None:
        scenario = scenario.override(duration=float(duration), faults=[], relinks=[])
    out_fits: dict[str, Any] = {}
    boxes: dict[str, Any] = {}
    for kind in fits:
        spec = FIT_KINDS[kind]
        started = time.perf_counter()
        law = cast(Literal["plan", "none"], spec["feedforward"])
        model_input = cast(ModelInput, spec["model_input"])
        runs = fault_free_runs(scenario, seeds, law, ideal)
        per_seed = [identify_fleet(r, model_input=model_input) for r in runs]
        mean = averaged_fits(per_seed)
        vehicles: dict[str, Any] = {}
        for v, f in enumerate(mean):
            miss_w, miss_z = polytope_miss(f.omega, f.xi)
            vehicles[str(f.vehicle)] = {
                "omega": f.omega,
                "xi": f.xi,
                "rmse_m": f.rmse,
                "r2_track": f.r2_tracking,
                "r2_target": f.r2_target,
                "on_bound": f.at_bound,
                "omega_spread": f.omega_spread,
                "xi_spread": f.xi_spread,
                "per_seed": {
                    "omega": [run[v].omega for run in per_seed],
                    "xi": [run[v].xi for run in per_seed],
                },
                "in_paper_box": in_polytope(f.omega, f.xi),
                "paper_box_miss": {"omega": miss_w, "xi": miss_z},
            }
        out_fits[kind] = vehicles
        boxes[kind] = {
            name: {
                "vehicles": list(members),
                "omega": [
                    min(vehicles[str(i)]["omega"] for i in members),
                    max(vehicles[str(i)]["omega"] for i in members),
                ],
                "xi": [
                    min(vehicles[str(i)]["xi"] for i in members),
                    max(vehicles[str(i)]["xi"] for i in members),
                ],
            }
            for name, members in BOX_VEHICLES.items()
            if all(str(i) in vehicles for i in members)
        }
        if progress is not None:
            progress(f"{kind}: {len(runs)} run(s) fitted in {time.perf_counter() - started:.1f} s")
    w0, z0 = POLYTOPE_NOMINAL
    return {
        "scenario": scenario.name,
        "fits": out_fits,
        "boxes": boxes,
        "paper_box": {
            "omega": [w0 * (1 - POLYTOPE_SPREAD), w0 * (1 + POLYTOPE_SPREAD)],
            "xi": [z0 * (1 - POLYTOPE_SPREAD), z0 * (1 + POLYTOPE_SPREAD)],
        },
        "settings": {
            "seeds": [int(s) for s in seeds],
            "ideal_sensors": bool(ideal),
            "duration_s": scenario.duration,
            "window": "whole run (fault-free: faults and relinks removed)",
            "averaging": "mean of the per-seed fits; spreads are sample standard deviations",
            "fit_kinds": {
                k: {**FIT_KINDS[k], "guidance": GUIDANCE_LAWS[FIT_KINDS[k]["feedforward"]]}
                for k in fits
            },
            "model_inputs": MODEL_INPUTS,
            "units": {"omega": "rad/s", "rmse_m": "m", "paper_box_miss.omega": "rad/s"},
        },
        "version": __version__,
    }


def load_identified(fit: str = "plan-law", name: str = "paper") -> dict[int, tuple[float, float]]:
    """The packaged identified (ω, ξ) per vehicle (docs/identification.md, decisions I3, I4).

    Parameters
    ----------
    fit : {"plan-law", "printed-law"}
        Fit kind (:data:`FIT_KINDS`): the plan-equivalent input of a vehicle that flies the
        plan feed-forward (the ``paper`` scenario as flown), or the target input of the
        printed law.
    name : str
        Scenario whose packaged file ``data/identified_<name>.json`` is read.

    Returns
    -------
    dict
        Vehicle number (1 is the leader) → (ω rad/s, ξ).

    Raises
    ------
    ModelError
        If no file is packaged for ``name`` or it holds no fit ``fit``; the message lists
        what is available.
    """
    from importlib import resources

    from formation_dfd.errors import ModelError

    data = resources.files("formation_dfd") / "data"
    available = sorted(
        p.name[len("identified_") : -len(".json")]
        for p in data.iterdir()
        if p.name.startswith("identified_") and p.name.endswith(".json")
    )
    if name not in available:
        raise ModelError(
            f"no identified fleet packaged for scenario {name!r}; available: "
            f"{', '.join(available)} (regenerate with scripts/identified_fleet.py)"
        )
    payload = json.loads((data / IDENTIFIED_FILE.format(name=name)).read_text())
    if fit not in payload["fits"]:
        raise ModelError(
            f"unknown fit {fit!r} for scenario {name!r}; available: {', '.join(payload['fits'])}"
        )
    return {
        int(v): (float(entry["omega"]), float(entry["xi"]))
        for v, entry in sorted(payload["fits"][fit].items(), key=lambda kv: int(kv[0]))
    }
