"""The one Numba decorator of the package's compiled kernels.

``error_model="numpy"``: a division by zero gives inf/NaN (caught by the simulator's finite-state
check and reported as a status) instead of raising, which lets LLVM drop a branch per division;
on the RK4 step this is 2.4× faster. ``cache=True`` keeps the machine code between sessions.
"""

from __future__ import annotations

import functools

import numba

jit = functools.partial(numba.njit, cache=True, error_model="numpy")
