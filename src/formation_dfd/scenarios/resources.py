"""What a run of a scenario needs from the machine, estimated from counts alone.

The memory of a run grows with the number of vehicles: the traces (every signal of every
vehicle, once per ``record_interval``) and the bookkeeping built before the loop (the sensing
graph, the packed tables of the kernel). Both are estimated in O(1) from the counts, so that a
scenario of a billion vehicles is refused at once, not after minutes spent building its graph
or with a MemoryError.
"""

from __future__ import annotations

import os

from formation_dfd.errors import ScenarioError

# Peak measured with tracemalloc while validating and packing a 20,000-vehicle string
# (graph, initial state, fault and link tables): 665 B a vehicle; 1 kB leaves room for
# other graphs and the copies the run makes.
BOOKKEEPING_BYTES_PER_VEHICLE = 1024


def free_memory_bytes() -> int | None:
    """Memory available to a new allocation, bytes; None where unknown.

    Linux's ``MemAvailable`` (free memory plus the page cache it can reclaim) where there is
    one, else the free physical pages; the cache would otherwise make a machine that has read
    many files look full.
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def run_memory_bytes(n_vehicles: int, n_samples: int, n_links: int, n_slots: int = 0) -> int:
    """Bytes a run needs: its traces plus the per-vehicle bookkeeping; O(1) in every count.

    Parameters
    ----------
    n_vehicles : int
        Vehicles of the formation.
    n_samples : int
        Recorded samples (steps // record_every + 1).
    n_links : int
        Widest row of the sensing graph (links of one vehicle).
    n_slots : int
        Detector slots per vehicle (0 without detectors).
    """
    # Imported here: the traces' module pulls in the compiled dynamics, not needed to read a
    # scenario.
    from formation_dfd.results.result import Traces

    per_vehicle = Traces.nbytes_for(n_samples, 1, n_links, n_slots) + BOOKKEEPING_BYTES_PER_VEHICLE
    return n_vehicles * per_vehicle


def check_memory(needed: int, free: int | None, what: str, fix: str) -> None:
    """Refuse ``needed`` bytes over half the ``free`` memory (None: unknown, accepted).

    Half: the traces are held once by the run and about once more while the xarray Dataset
    and the NetCDF file are built.

    Raises
    ------
    ScenarioError
        "``what`` need(s) ... GB, more than half the ... GB of free memory: ``fix``".
    """
    if free is not None and needed > free // 2:
        raise ScenarioError(
            f"{what} need {needed / 1e9:.3g} GB, more than half the {free / 1e9:.1f} GB of free "
            f"memory: {fix}"
        )
