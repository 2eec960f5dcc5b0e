"""The packages' public names: every one importable, none loaded before it is used."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

PACKAGES = ("diagnostics", "diagnostics.recordings", "diagnostics.orders", "diagnostics.attribution",
            "diagnostics.learned",
            "simulator", "service")


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_is_importable(package: str) -> None:
    """``from package import *`` gives every name of ``__all__``, each from its module."""
    module = importlib.import_module(package)
    namespace: dict[str, object] = {}
    exec(f"from {package} import *", namespace)  # noqa: S102 - the star import under test
    assert set(module.__all__) <= set(namespace)
    assert set(module.__all__) <= set(dir(module))


def test_an_unknown_name_is_an_attribute_error() -> None:
    """A misspelt name fails as any missing attribute does, naming the package."""
    import diagnostics

    with pytest.raises(AttributeError, match="'diagnostics' has no attribute 'diagnosis_report'"):
        diagnostics.diagnosis_report  # noqa: B018


def test_importing_the_errors_loads_no_numerical_library() -> None:
    """The command line imports ``diagnostics.errors`` before anything else: the package's
    ``__init__`` must not pull NumPy, SciPy, numba or pydantic in with it."""
    code = ("import sys, diagnostics.errors; "
            "print(sorted(m for m in ('numpy', 'scipy', 'numba', 'pydantic') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


def test_the_library_example_runs() -> None:
    """The package docstring's example: a recording, its gear context, its diagnosis."""
    from diagnostics import Diagnosis, DiagnosisReport, diagnose, gear_context
    from simulator.recording import simulate_recording
    from simulator.scenario import scenario_from_dict

    recording = simulate_recording(scenario_from_dict({
        "gearset": {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4},
        "operating": {"mesh_frequency_hz": 1400.0},
        "faults": [{"member": "planet", "planet": 1, "runout_um": 20.0}],
        "sensor": {"sample_rate_hz": 12_000.0, "duration_s": 3.0}}))
    diagnosis = diagnose(recording, gear_context(recording))
    assert isinstance(diagnosis, Diagnosis) and isinstance(diagnosis.report, DiagnosisReport)
    assert [a.source for a in diagnosis.report.attributions] == ["planet"]
