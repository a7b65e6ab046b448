"""
Thresholds from fault-free flights, then a small campaign
=========================================================

Sec. III.C: a threshold J_th must sit above the residue's rms in fault-free flight. The
:func:`formation_dfd.calibrate_thresholds` job flies the scenario without its faults over many
noise seeds and sets each (watcher, watched) pair's J_th at its largest fault-free peak × 1.2.
A Monte Carlo campaign (:func:`formation_dfd.run_campaign`, on Dask) then flies faulty and
fault-free runs with them and counts detections and false alarms.

Here on four vehicles and 120 s, few seeds: a few seconds each, evaluated by the paper's rms
window so that the analytic J_th of Eqs. (24)-(27) can stand beside the calibrated ones
(``paper`` itself evaluates by the GLR, whose thresholds are levels of its G and are calibrated
the same way). The paper's scenario and ``--seeds 600`` are what ``formation-dfd thresholds`` is
for.
"""

# %%
import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

import formation_dfd as fd

folder = Path(tempfile.mkdtemp())
scenario = fd.load_scenario("paper").override(
    n_vehicles=4,
    duration=120.0,
    faults=[{"vehicle": 2, "time": 70.0, "kind": "hardover", "motor": 1}],
    detection={"evaluation": "rms", "thresholds": "calibrated"},
)
calibrated = fd.calibrate_thresholds(scenario, seeds=8, workers=1, out=folder / "thresholds")
doc = calibrated.document
assert doc == json.loads((folder / "thresholds" / "thresholds.json").read_text())
print("watcher watched  role      J_th (m)  fault-free peak (m)  analytic J_th (m)")
for pair in doc["pairs"]:
    print(
        f"{pair['watcher']:>7} {pair['watched']:>7}  {pair['role']:<8}  {pair['threshold_m']:.4f}"
        f"    {pair['peak_max_m']:.4f}               {pair['analytic_threshold_m']:.4f}"
    )

# %%
# The campaign: the scenario with these thresholds, faulty (a hardover on vehicle 2) and
# fault-free, four seeds each, all without recovery (no re-link past an alarmed vehicle): the
# ROC over the threshold scale needs such runs, since with recovery an alarm changes the flight
# after it; both parts are then one condition of the analysis.
(folder / "scenario.toml").write_text(
    fd.scenario_to_toml(
        scenario.override(detection={"thresholds": str(folder / "thresholds" / "thresholds.json")})
    )
)
(folder / "campaign.toml").write_text(
    f"""
name = "gallery"
description = "four vehicles, calibrated thresholds: hardover on 2 and fault-free"
scenario = "{folder / "scenario.toml"}"

[[parts]]
name = "hardover"
seeds = {{ count = 4, first_seed = 0 }}
faulty = [2]
fault_time = [70.0]
fault_kind = ["hardover"]
recovery = [false]

[[parts]]
name = "fault-free"
seeds = {{ count = 4, first_seed = 0 }}
faulty = []
recovery = [false]
"""
)
# A Dask cluster of one thread in this process (a script that starts worker processes needs
# an ``if __name__ == "__main__":`` guard; ``workers=N`` starts N of them).
from distributed import LocalCluster  # noqa: E402

spec = fd.load_campaign(folder / "campaign.toml")
with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
    outcome = fd.run_campaign(spec, folder / "campaign", scheduler=c.scheduler_address)
analysis = fd.analyze_campaign(folder / "campaign")
print(f"{outcome.recorded} runs recorded in {outcome.wall_s:.1f} s, {outcome.failed} failed")
print(json.dumps(analysis["false_alarms"], indent=1)[:600])

# %%
# The figures of the analysis, as ``formation-dfd analyze`` writes them; here the ROC: detection
# against false alarm per run as the thresholds are scaled.
pngs = sorted((folder / "campaign" / "analysis").glob("*.png"))
print([p.name for p in pngs])
fig, ax = plt.subplots(figsize=(8, 5), layout="constrained")
ax.imshow(plt.imread(folder / "campaign" / "analysis" / "roc.png"))
ax.set_axis_off()
plt.show()
