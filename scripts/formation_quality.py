"""Formation quality of the fault-free paper scenario over several seeds, for both laws.

Prints, per follower, the mean and max spacing error (after 60 s) for the plan feed-forward law
and the printed law of Eq. (A4), with Table 1's noise and with ideal sensors, and the straight-leg
spacing; draws docs/figures/spacing_along_string.png.

    python scripts/formation_quality.py [--seeds 8] [--out docs/figures]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from formation_dfd import load_scenario, simulate


def measure(law: str, ideal: bool, seeds: int) -> dict[str, np.ndarray]:
    """Spacing statistics per follower over ``seeds`` runs, arrays shaped (seeds, 8)."""
    sc = load_scenario("paper").override(
        faults=[], guidance={"feedforward": law}, sensors={"ideal": ideal}
    )
    means, maxes, legs = [], [], []
    for seed in range(1 if ideal else seeds):
        r = simulate(sc, seed=seed)
        stats = r.spacing_statistics()
        means.append([v["mean"] for v in stats.values()])
        maxes.append([v["max"] for v in stats.values()])
        leg = (r.time > 160) & (r.time < 195)  # second leg, away from both corners
        legs.append(r.spacing_error()[leg, 1:].mean(axis=0))
    return {"mean": np.array(means), "max": np.array(maxes), "leg": np.array(legs)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    ids = np.arange(2, 10)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    table = {}
    for law, ax in zip(("plan", "none"), axes, strict=True):
        for ideal, style in ((False, "o-"), (True, "s--")):
            m = measure(law, ideal, args.seeds)
            key = f"{'plan feed-forward' if law == 'plan' else 'printed (A4)'}, " + (
                "ideal sensors" if ideal else f"Table 1 noise ({args.seeds} seeds)"
            )
            table[key] = {
                "mean_m": np.round(m["mean"].mean(0), 3).tolist(),
                "worst_mean_m": np.round(m["mean"].max(0), 3).tolist(),
                "max_m": np.round(m["max"].max(0), 2).tolist(),
                "straight_leg_mean_m": np.round(m["leg"].mean(0), 3).tolist(),
            }
            label = "ideal sensors" if ideal else "Table 1 noise"
            ax.plot(ids, m["mean"].mean(0), style, label=f"mean, {label}")
            if not ideal:
                ax.fill_between(ids, m["mean"].min(0), m["mean"].max(0), alpha=0.2)
            ax.plot(ids, m["leg"].mean(0), style, alpha=0.5, label=f"straight leg, {label}")
        ax.set_title("A4 + plan feed-forward" if law == "plan" else "A4 as printed")
        ax.set_xlabel("vehicle (position in the string)")
        ax.set_ylabel("spacing error (m)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].axhline(0.25, color="r", ls=":", lw=1)
    fig.suptitle("Fault-free paper scenario: spacing error along the string (after 60 s)")
    fig.tight_layout()
    fig.savefig(args.out / "spacing_along_string.png", dpi=110)
    (args.out / "formation_quality.json").write_text(json.dumps(table, indent=1) + "\n")
    for key, row in table.items():
        print(key)
        for name, values in row.items():
            print(f"  {name:20s} " + " ".join(f"{x:6.3f}" for x in values))


if __name__ == "__main__":
    main()
