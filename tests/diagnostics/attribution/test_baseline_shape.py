"""The held member of simulated records against a simulated baseline: shape, not loudness.

The paper's 80/30/140 set, ring fixed (``H_r/c = 1``), 30 carrier revolutions at 10 rev/s with
a tachometer, white noise 50 dB under the record's RMS (each record its own seed). A healthy
record louder or quieter than its healthy baseline, at a speed 1-2 % off, changes every grid
line alike: no attribution. A ring run-out changes the lines' shape (its modulation across each
planet's pass: the phase of the lines grows across the band), and is still found.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.recordings.recording import Recording
from simulator.recording import simulate_recording
from simulator.scenario import scenario_from_dict

MESH_HZ, CARRIER_HZ, REVOLUTIONS = 1400.0, 10.0, 30
SNR_50_DB = 10 ** (-50 / 20)


@functools.cache
def simulated(mesh_hz: float = MESH_HZ, ring_runout_um: float = 0.0) -> Recording:
    faults = [{"member": "ring", "runout_um": ring_runout_um, "modulation": "am+fm"}] \
        if ring_runout_um else []
    return simulate_recording(scenario_from_dict({
        "gearset": {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4,
                    "fixed": "ring", "pressure_angle_deg": 22.5},
        "operating": {"mesh_frequency_hz": mesh_hz, "sun_torque_nm": 500.0},
        "model": {"convention": "physical", "fm_form": "phase"}, "faults": faults,
        "sensor": {"sample_rate_hz": 12_000.0, "duration_s": REVOLUTIONS / CARRIER_HZ,
                   "tachometer": True, "s_sun": 0.0, "s_ring": 1.0}}))


def measured(record: Recording, seed: int, gain: float = 1.0) -> Recording:
    """The record times ``gain`` (another load, another sensor mounting) plus white noise."""
    x = gain * record.acceleration_m_s2
    noise = np.random.default_rng(seed).normal(0.0, SNR_50_DB * float(np.std(x)), x.size)
    return Recording(record.sample_rate_hz, record.start_time_s, x + noise, record.tachometer_v,
                     {}, record.scenario, record.ground_truth, None, "memory")


@functools.cache
def baseline() -> Recording:
    return measured(simulated(), seed=1234)


@pytest.mark.slow
@pytest.mark.parametrize(("gain", "speed"), [(0.85, 1.01), (0.92, 1.02), (1.08, 1.01),
                                             (1.15, 1.02)])
def test_a_louder_or_quieter_healthy_record_is_healthy(gain: float, speed: float) -> None:
    """Scaled by 0.85-1.15 and 1-2 % faster: every grid line changes by 5-20 %, all alike; the
    gain (and the dynamic response's rise with speed) is taken out and reported, never a fault.
    (A comparison of the raw lines reports a ring run-out here every time.)"""
    rec = measured(simulated(MESH_HZ * speed), seed=int(1000 * gain), gain=gain)
    report = diagnose(rec, gear_context(rec), baseline()).report
    assert report.attributions == () and report.healthy
    comparison = report.baseline
    assert comparison is not None and comparison.changed_lines == 0
    # 2N + 2 = 10 lines each side of each compared mesh harmonic's centre: the first, and the
    # simulator's second and third when their grid lines stand out in both records.
    assert comparison.lines_compared in (21, 42, 63) and comparison.gain_phase_deg is not None
    assert comparison.speed_ratio == pytest.approx(speed, abs=2e-4)
    # The simulated mesh response rises with the speed: about 2.9 % per % here.
    assert comparison.gain_ratio == pytest.approx(gain * (1 + 2.9 * (speed - 1)), rel=0.01)
    noted = any("than its baseline" in w for w in report.warnings)
    assert noted == (abs(comparison.gain_ratio - 1) > 0.1)


@pytest.mark.slow
@pytest.mark.parametrize(("runout_um", "gain"), [(10.0, 1.1), (20.0, 0.9), (30.0, 1.0)])
def test_a_held_ring_runout_is_found_whatever_the_gain(runout_um: float, gain: float) -> None:
    """A ring run-out of 10-30 um with the ring fixed, the record 10 % louder or quieter: the
    change of the lines' shape is left by the gain and still found."""
    rec = measured(simulated(ring_runout_um=runout_um), seed=int(runout_um), gain=gain)
    report = diagnose(rec, gear_context(rec), baseline()).report
    assert [(a.source, a.method) for a in report.attributions] == [("ring", "baseline-change")]
    assert report.attributions[0].score_log10_p_noise < -10
    assert report.baseline.gain_ratio == pytest.approx(gain, rel=0.01)
