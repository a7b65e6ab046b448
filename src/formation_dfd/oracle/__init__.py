"""The plain NumPy loop that the compiled one is held to.

``numpy_loop`` flies a scenario with the same equations as :mod:`formation_dfd.simulation.kernel`
written a second time, vectorised over the fleet, without Numba: the tests compare the two
run for run, and ``benchmarks/simulate.py`` prints their speed ratio. Nothing in the package
imports it.
"""
