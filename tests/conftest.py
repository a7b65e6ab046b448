"""Shared test settings."""

from hypothesis import settings

# Numba compiles on a test's first call: timing deadlines would measure the compiler.
settings.register_profile("formation-dfd", deadline=None, max_examples=60)
settings.load_profile("formation-dfd")


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def hardover_scenario():
    """Three vehicles of ``paper`` for 14 s, every step recorded, a hardover of motor 1 on
    vehicle 2 at 8 s, detectors on (analytic thresholds, no recovery): the short faulty run the
    telemetry tests replay. Called with ``ideal`` (ideal sensors or Table 1's)."""
    from formation_dfd.scenarios import load_scenario

    def make(ideal: bool = True):
        return load_scenario("paper").override(
            n_vehicles=3,
            duration=14.0,
            record_interval=0.01,
            sensors={"ideal": ideal},
            faults=[{"vehicle": 2, "time": 8.0, "kind": "hardover", "motor": 1}],
            detection={
                "enabled": True,
                "thresholds": "analytic",
                "evaluation": "rms",
                "recovery": False,
            },
        )

    return make


@pytest.fixture(scope="session")
def load_script():
    """Import a file that is not a module of the package (an example, a script) by its path:
    ``load_script(path)`` gives the module, named after the file."""
    import importlib.util

    def load(path):
        spec = importlib.util.spec_from_file_location(f"_script_{path.stem}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load
