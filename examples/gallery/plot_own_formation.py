"""
Your own formation from a TOML file
===================================

A scenario is one TOML file, checked by one schema (:class:`formation_dfd.Scenario`): every key
left out takes the paper's value. ``formation-dfd show paper`` prints them all, each with its
unit. Here: five vehicles on a circle, a loss of effectiveness on vehicle 3's motor 2.
"""

# %%
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import formation_dfd as fd

TOML = """
name = "five on a circle"
description = "five vehicles on a 40 m circle, vehicle 3's motor 2 at 30 % from t = 40 s"
n_vehicles = 5
duration = 80.0

[trajectory]
kind = "circle"
radius = 40.0

[[faults]]
vehicle = 3
time = 40.0
kind = "loss_of_effectiveness"
motor = 2
effectiveness = 0.3
"""
folder = Path(tempfile.mkdtemp())
path = folder / "five_on_a_circle.toml"
path.write_text(TOML)
scenario = fd.load_scenario(path)
print(scenario.name, "-", scenario.n_vehicles, "vehicles,", scenario.duration, "s")

# %%
# What the file did not say came from the paper; :func:`formation_dfd.scenario_to_toml` writes
# the whole scenario back, commented (here its first lines).
print("\n".join(fd.scenario_to_toml(scenario).splitlines()[:12]))

# %%
# Fly it and draw the paths and the spacing errors.
result = fd.simulate(scenario, seed=1)
ds = result.dataset
fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.5), layout="constrained")
for v in ds["vehicle"].values:
    x = ds["state"].sel(vehicle=v, state_channel="x")
    y = ds["state"].sel(vehicle=v, state_channel="y")
    ax.plot(x, y, lw=1, label=f"{v}")
ax.set(xlabel="east (m)", ylabel="north (m)", aspect="equal", title="paths")
ax.legend(title="vehicle", fontsize=8)
spacing = result.spacing_error()
for v in range(1, scenario.n_vehicles):
    bx.plot(result.time, spacing[:, v], lw=1, label=f"{v + 1}")
bx.axvline(40.0, color="k", ls=":", lw=1, label="fault")
bx.set(xlabel="time (s)", ylabel="spacing error (m)", title="followers' spacing error")
bx.legend(title="vehicle", fontsize=8)
plt.show()
print(result.summary()["detection"]["detections"])
