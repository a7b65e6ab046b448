"""
The detectors on flight logs (telemetry)
========================================

The onboard detectors also run outside the simulator, on logs of any formation: ``formation-dfd
detect LOG --formation F``, or in Python
:func:`formation_dfd.workflows.detect.detect_telemetry`. A log is a tidy table, one row per
sample: ``t`` (s), ``vehicle``, ``kind`` = ``gps`` with ``x, y, z`` (m, east-north-up), or
``relative`` with ``target, dx, dy, dz``. Here the log is made from a run of ours (ideal
sensors, so the loop's detectors saw the true positions): the detectors on the log find the
run's alarms at the run's times.
"""

# %%
# A short flight: four vehicles in a string, a hardover of vehicle 3's motor 2 at 6 s, every
# step recorded; ideal sensors and no recovery, so that the log below is what the loop's
# detectors were fed.
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import formation_dfd as fd
from formation_dfd.workflows.detect import detect_telemetry

faults = [{"vehicle": 3, "time": 6.0, "kind": "hardover", "motor": 2}]
detection = {"enabled": True, "thresholds": "analytic", "evaluation": "rms", "recovery": False}
flight = {"n_vehicles": 4, "duration": 12.0, "record_interval": 0.01}
scenario = fd.load_scenario("paper").override(
    **flight, faults=faults, sensors={"ideal": True}, detection=detection
)
run = fd.simulate(scenario, seed=7)

# %%
# Its log, from the run's dataset (xarray, to pandas): one gps row per vehicle and step; a
# column the detectors do not know (the battery) is ignored.
folder = Path(tempfile.mkdtemp())
log = folder / "flight.csv"
xyz = run.dataset["state"].sel(state_channel=["x", "y", "z"])
rows = xyz.to_series().unstack("state_channel").reset_index().rename(columns={"time": "t"})
rows.insert(2, "kind", "gps")
rows["battery_v"] = 12.1
rows.to_csv(log, index=False)
formation = folder / "formation.toml"
formation.write_text(
    'follows = { "2" = 1, "3" = 2, "4" = 3 }\n[detection]\nthresholds = "analytic"\n'
)
print(log.read_text().splitlines()[:4])

# %%
# The table as the detectors read it (checked row by row), then the detection.
table = fd.read_telemetry(log, vehicles=[1, 2, 3, 4])
print(len(table), "samples of vehicles", table.vehicles)
found = detect_telemetry([log], formation, out=folder / "detect")
on_log = [(a["watcher"], a["watched"], a["time_s"], a["axis"]) for a in found.alarms]
print("alarms on the log:  ", on_log)
in_loop = [(a.watcher, a.watched, a.time_s, a.axis) for a in run.detection.alarms]
print("alarms in the loop:", in_loop)

# %%
# ``residues.png``, as the command writes it.
fig, ax = plt.subplots(figsize=(8, 5), layout="constrained")
ax.imshow(plt.imread(folder / "detect" / "residues.png"))
ax.set_axis_off()
plt.show()
