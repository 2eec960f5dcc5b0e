"""No ghost member beside a strong fault (families.explained_families), on simulated records.

A strong planet run-out of the simulator puts lines at the sun's orders 55-65 dB under its own
family's power (products the fit of pure sideband lines leaves: AM x FM, the dynamics' coupling
of one gear's modulation into the others' meshes). Against the local residual alone they stood
13-24 dB out and made a second attribution at 100 %; against what the planet family explains
(``intermodulation_floor``) they do not. Two faults of comparable strength are both named.

The records are drawn from the dataset spec they were found with (``sidebands dataset``), so the
test builds the same scenarios with the dataset API.
"""

from __future__ import annotations

import copy
from functools import cache

import pytest

from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.report import DiagnosisReport
from simulator.dataset.draw import draw_recording
from simulator.dataset.spec import dataset_spec_from_dict
from simulator.recording import simulate_recording
from simulator.scenario import Scenario

pytestmark = [pytest.mark.slow, pytest.mark.filterwarnings("ignore::UserWarning")]

#: The spec of the records the ghosts were seen on: two gear sets, a planet or a sun run-out of
#: 20-30 um (AM + FM), a carrier tachometer, 12 s.
SPEC = {
    "gearset": {"choice": [
        {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140,
         "planet_angles_deg": [0, 90, 180, 270], "fixed": "ring", "pressure_angle_deg": 22.5},
        {"sun_teeth": 61, "planet_teeth": 24, "ring_teeth": 109, "n_planets": 5,
         "fixed": "ring", "pressure_angle_deg": 20.0},
    ]},
    "operating": {"mesh_frequency_hz": {"range": [350.0, 450.0]}, "sun_torque_nm": 500.0},
    "sensor": {"sample_rate_hz": 20000.0, "duration_s": 12.0,
               "noise_rms_m_s2": {"range": [0.0005, 0.002]}, "tachometer": True},
    "dataset": {"count": 6, "seed": 11, "format": "mcap", "healthy_fraction": 0.34},
    "faults": [
        {"member": "planet", "planet": "any", "runout_um": {"range": [20.0, 30.0]},
         "phase_deg": 0.0, "modulation": "am+fm"},
        {"member": "sun", "runout_um": 25.0, "phase_deg": 0.0, "modulation": "am+fm"},
    ],
}


@cache
def _scenario(count: int, seed: int, index: int, noise: float | None = None,
              healthy_fraction: float | None = None) -> Scenario:
    """Record ``index`` of the spec with that count and seed (and noise, healthy fraction)."""
    spec = copy.deepcopy(SPEC)
    spec["dataset"].update(count=count, seed=seed)
    if healthy_fraction is not None:
        spec["dataset"]["healthy_fraction"] = healthy_fraction
    if noise is not None:
        spec["sensor"]["noise_rms_m_s2"] = noise
    draw = draw_recording(dataset_spec_from_dict(spec), index)
    assert draw.scenario is not None
    return draw.scenario


def _report(scenario: Scenario) -> DiagnosisReport:
    recording = simulate_recording(scenario)
    return diagnose(recording, gear_context(recording)).report


@pytest.mark.parametrize(("index", "planet"), [(0, 2), (5, 1)])
def test_a_strong_planet_runout_of_the_dataset_names_only_the_planet(index: int,
                                                                     planet: int) -> None:
    """Records 000000 (80/30/140, planet 2, 21.5 um: planet lines 73 dB, a sun summed power of
    14 dB) and 000005 (61/24/109, planet 1, 26.4 um: 86 dB, sun lines of 24 dB) of
    ``sidebands dataset`` on the spec: the planet, and no sun."""
    scenario = _scenario(6, 11, index)
    assert [(f.member, f.planet) for f in scenario.faults] == [("planet", planet)]
    report = _report(scenario)
    assert [(a.source, a.planet) for a in report.attributions] == [("planet", planet)]
    assert any("sun family" in note and "not a second fault" in note
               for note in report.ambiguities)
    attribution = report.attributions[0]
    # The raw statistic behind the confidence is not saturated (the confidence is 1.0).
    assert attribution.score_log10_p_noise is not None and attribution.score_log10_p_noise < -300


@pytest.mark.parametrize(("count", "seed", "index", "member"),
                         [(10, 123, 2, "sun"), (12, 7, 9, "sun"), (10, 123, 8, "planet")])
def test_a_strong_single_fault_yields_no_second_member(count: int, seed: int, index: int,
                                                       member: str) -> None:
    """Strong single run-outs (20-30 um, noise 0.5 mm/s^2) whose other member's lines stood 16-20
    dB over the local residual: only the faulty member is named."""
    scenario = _scenario(count, seed, index, noise=0.0005, healthy_fraction=0.0)
    assert [f.member for f in scenario.faults] == [member]
    report = _report(scenario)
    assert [a.source for a in report.attributions] == [member]


@pytest.mark.parametrize("index", [0, 5])
def test_a_sun_and_planet_double_fault_names_both(index: int) -> None:
    """A sun run-out of 25 um added to records 000000 and 000005's planet run-out: two faults of
    comparable strength, both named (the weaker is judged against what the stronger explains,
    and stands far above it)."""
    planet_fault = _scenario(6, 11, index)
    sun = next(s for i in range(6) for s in [_scenario(10, 123, i, 0.0005, 0.0)]
               if s.faults[0].member == "sun")
    double = planet_fault.model_copy(update={"faults": (*planet_fault.faults, sun.faults[0])})
    report = _report(double)
    named = {a.source: a.planet for a in report.attributions}
    assert set(named) == {"sun", "planet"}
    assert named["planet"] == planet_fault.faults[0].planet
