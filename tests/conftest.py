"""Shared test settings."""

from hypothesis import settings

# Numba compiles on a test's first call: timing deadlines would measure the compiler.
settings.register_profile("formation-dfd", deadline=None, max_examples=60)
settings.load_profile("formation-dfd")
