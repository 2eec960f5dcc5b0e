"""Simulated records of other tachometers (issues 11, 12) diagnosed from the record alone.

The simulator's ``[sensor]`` puts the tachometer on any turning shaft (``tachometer_shaft``),
with any pulse count (``tachometer_pulses_per_revolution``) and, on the carrier, at any angle
before planet 1 enters the transducer's view (``planet1_offset_deg``); the record's ground truth
says so, and :func:`~diagnostics.diagnosis.gear_context` reads it. One run-out of planet 2 on the
paper's 80/30/140 set (4 planets at 90 deg, ring fixed), 1400 Hz mesh (carrier 10 rev/s, sun
27.5 rev/s), 3 s (30 carrier turns, what separates the families) with noise 30 dB under the
signal (0.46 m/s^2 against 14.5 m/s^2 RMS).

The sample rate, 11 kHz, puts a whole number of samples in every turn of the carrier (1100) and
of the sun (400). At 12 kHz the sun's 436.36 samples put its pulses at a sample phase that comes
back every 11 pulses (4 carrier turns), and the tachometer's edge-timing error (up to 0.02
sample for the simulated edge) repeating so modulates the mesh phase at quarter carrier orders:
a false sun family at H_m +/- 1.75 (the expected failure at the end of this module).
"""

from __future__ import annotations

import functools
from typing import Any

import pytest

from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.errors import InputError
from diagnostics.recordings.recording import Recording
from simulator.recording import simulate_recording
from simulator.scenario import scenario_from_dict

TABLES: dict[str, Any] = {
    "gearset": {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4,
                "fixed": "ring", "pressure_angle_deg": 22.5},
    "operating": {"mesh_frequency_hz": 1400.0, "sun_torque_nm": 500.0}}
NOISE_30_DB = 0.46


@functools.cache
def planet2_record(sample_rate_hz: float = 11_000.0, **sensor: Any) -> Recording:
    """A planet-2 run-out (20 um, AM and FM) recorded with the given ``[sensor]`` keys."""
    return simulate_recording(scenario_from_dict({
        **TABLES, "faults": [{"member": "planet", "planet": 2, "runout_um": 20.0}],
        "sensor": {"sample_rate_hz": sample_rate_hz, "duration_s": 3.0,
                   "noise_rms_m_s2": NOISE_30_DB, "seed": 3, **sensor}}))


def attributions(recording: Recording, tables: dict[str, Any] | None = None) -> list:
    report = diagnose(recording, gear_context(recording, tables)).report
    return [(a.source, a.planet) for a in report.attributions]


def test_input_shaft_tachometer_names_the_planet_but_not_which():
    """The sun turns 1 + Z_r/Z_s = 2.75 times per carrier turn: its pulses, scaled by that ratio,
    give the carrier's angle and the planet's family stands at its orders. But four sun pulses
    come at four carrier angles, none of them tied to planet 1: no planet can be named."""
    rec = planet2_record(tachometer_shaft="input")
    assert rec.ground_truth["tachometer"]["member"] == "sun"
    assert gear_context(rec).tachometer_member == "sun"
    report = diagnose(rec, gear_context(rec)).report
    assert report.record.speed_source == "tachometer"
    assert report.record.speed_hz == pytest.approx(10.0, rel=1e-4)
    assert attributions(rec) == [("planet", None)]


def test_sixty_pulse_carrier_encoder_names_the_planet_but_not_which():
    """60 pulses per carrier turn give the angle to 1/60 turn, but all pulses look alike: which
    one is at planet 1 is unknown, so no planet can be named."""
    rec = planet2_record(tachometer_pulses_per_revolution=60)
    assert gear_context(rec).pulses_per_revolution == 60
    assert attributions(rec) == [("planet", None)]


def test_carrier_pulse_137_degrees_before_planet_1_names_planet_2():
    """The once-per-turn pulse 137 deg of carrier angle before planet 1 enters the view: the
    diagnosis's windows, shifted by the offset the record carries, put planet 2's family in
    planet 2's window (90 deg after planet 1's)."""
    rec = planet2_record(planet1_offset_deg=137.0)
    assert gear_context(rec).planet1_offset_deg == 137.0
    assert attributions(rec) == [("planet", 2)]


def test_a_gear_file_without_the_offset_takes_it_from_the_record():
    """A ``--gearset`` file of the set alone, no ``[sensor]``: the offset is the record's
    (ground truth), and planet 2 is still named."""
    rec = planet2_record(planet1_offset_deg=137.0)
    assert attributions(rec, TABLES) == [("planet", 2)]


def test_an_offset_declared_one_planet_spacing_late_names_the_planet_before():
    """Declaring the pulse 227 deg (137 + 90) before planet 1 moves every window a planet spacing
    on: planet 2's family falls in the window the diagnosis then calls planet 1's. The declared
    offset is what names the planet."""
    rec = planet2_record(planet1_offset_deg=137.0)
    assert attributions(rec, {**TABLES, "sensor": {"planet1_offset_deg": 227.0}}) == [
        ("planet", 1)]


def test_a_wrong_declared_pulse_count_is_refused_naming_the_right_one():
    """Read as one pulse per turn, a 60-pulse encoder gives 600 rev/s for a carrier declared at
    10 rev/s: the diagnosis refuses and says 60 pulses per revolution agree."""
    rec = planet2_record(tachometer_pulses_per_revolution=60)
    tables = {**TABLES, "sensor": {"tachometer_pulses_per_revolution": 1}}
    with pytest.raises(InputError, match="tachometer_pulses_per_revolution = 60") as err:
        diagnose(rec, gear_context(rec, tables))
    assert "600 rev/s" in err.value.reason and "10 rev/s" in err.value.reason


def test_edge_timing_at_a_recurring_sample_phase_makes_no_sun_family():
    """At 12002.5 Hz the carrier turns in 1200.25 samples: its pulse comes back at the same
    sample phase every 4 turns, and an edge-timing error that depends on that phase is a
    phase modulation of the mesh at quarter carrier orders, where the sun's family sits
    (H_m +/- 1.75). Only the planet may be attributed."""
    rec = planet2_record(sample_rate_hz=12_002.5)
    assert attributions(rec) == [("planet", 2)]
