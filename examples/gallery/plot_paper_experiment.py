"""
The paper's experiment and its residues
=======================================

Sec. IV of Léchevin and Rabbath (JGCD 2007): nine vehicles in a string, the leader on a
100 m square at 1 m/s, a hardover of one motor on vehicles 2 and 6 at t = 150 s. Each follower
runs, on board, the observer of Eq. (13) of the vehicle it follows and holds the rms of its
residue over τ = 1 s against a threshold (Eqs. (24)–(27)); vehicles 3 and 7 detect the faulty
2 and 6 and re-link past them (Fig. 5).
"""

# %%
# Fly it. The first run of a session compiles the simulation loop (10–30 s); a run then takes
# about a second.
import matplotlib.pyplot as plt

import formation_dfd as fd

scenario = fd.load_scenario("paper")
result = fd.simulate(scenario, seed=0)
summary = result.summary()
for faulty, found in sorted(summary["detection"]["detections"].items()):
    print(
        f"vehicle {faulty}: detected by {found['detected_by']} at {found['time_s']:.2f} s, "
        f"{found['delay_s']:.2f} s after the fault"
    )

# %%
# The residues' rms (Eq. (24)) of the two watchers that detect, with their thresholds: slot 0
# of each follower watches the vehicle it follows. The alarm is the first crossing.
ds = result.dataset
alarms = {(a["watcher"], a["watched"]): a for a in summary["detection"]["alarms"]}
fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5), layout="constrained")
for ax, (watcher, watched) in zip(axes, [(3, 2), (7, 6)], strict=True):
    rms = ds["residue_rms"].sel(vehicle=watcher, slot=0)
    for axis in rms["axis_xy"].values:
        ax.plot(ds["time"], rms.sel(axis_xy=axis), label=f"rms of r_{axis}")
    alarm = alarms[(watcher, watched)]
    ax.axhline(alarm["threshold"], color="k", ls="--", lw=1, label="threshold J_th")
    ax.axvline(alarm["time_s"], color="tab:red", lw=1, label=f"alarm, {alarm['time_s']:.2f} s")
    ax.set(ylabel="m", title=f"vehicle {watcher} watching vehicle {watched}", xlim=(100, 200))
    ax.set_ylim(0, 2.5 * alarm["threshold"])
    ax.legend(loc="upper left", fontsize=8)
axes[-1].set_xlabel("time (s)")
plt.show()

# %%
# The paths: the string re-links past the faulty vehicles, which drift out of the formation.
fig, ax = plt.subplots(figsize=(6, 6), layout="constrained")
state = ds["state"]
for v in ds["vehicle"].values:
    x = state.sel(vehicle=v, state_channel="x")
    y = state.sel(vehicle=v, state_channel="y")
    ax.plot(x, y, lw=1, label=f"{v}")
# the faulty 2 and 6 drift far off (hundreds of metres east): the view is held on the square
ax.set(xlim=(-15, 125), ylim=(-15, 125), aspect="equal")
ax.set(xlabel="east (m)", ylabel="north (m)", title="paths (the faulty 2 and 6 leave the view)")
ax.legend(title="vehicle", fontsize=7, ncols=3, loc="center")
plt.show()
