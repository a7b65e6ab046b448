"""The one Numba decorator of the package's compiled kernels.

``error_model="numpy"``: a division by zero gives inf/NaN (caught by the simulator's finite-state
check and reported as a status) instead of raising, which lets LLVM drop a branch per division;
on the RK4 step this is 2.4× faster. ``cache=True`` keeps the machine code between sessions.
"""

from __future__ import annotations

import functools

import numba

jit = functools.partial(numba.njit, cache=True, error_model="numpy")

# The per-step stage functions of the fleet loop allocate nothing. Compiled without Numba's
# reference counting, they skip the atomic incref/decref pairs that Numba otherwise emits for
# every array argument of an inlined helper at every vehicle (measured: the guidance and
# autopilot stage goes from 550 to 195 ns per vehicle-step). ``_nrt`` is a Numba compiler flag.
jit_stage = functools.partial(numba.njit, cache=True, error_model="numpy", _nrt=False)
