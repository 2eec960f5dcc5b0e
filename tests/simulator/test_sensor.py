"""The fixed transducer: planet-pass windows (Eq. 16), the McFadden-Smith rule, case (i)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics.attribution.planet_separation import PlanetView
from diagnostics.kinematics import GearSet, member_speeds
from diagnostics.orders.tachometer import detect_pulses, shaft_angle_from_tachometer
from simulator.recording import ground_truth, simulate_recording
from simulator.scenario import scenario_from_dict
from simulator.sensor import (
    planet_windows,
    tachometer_shaft,
    tachometer_signal,
    transducer_acceleration,
)
from tests.simulator.conftest import paper_fig04_dict, scenario_with

SEQUENTIAL = {"sun_teeth": 79, "planet_teeth": 31, "ring_teeth": 141, "n_planets": 4,
              "pressure_angle_deg": 22.5}


def line_amplitudes(signal: np.ndarray, fs: float, carrier_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Peak amplitudes of a record holding a whole number of carrier revolutions, and orders."""
    spectrum = np.abs(np.fft.rfft(signal)) * 2.0 / signal.size
    return np.fft.rfftfreq(signal.size, 1.0 / fs) / carrier_hz, spectrum


def at(orders: np.ndarray, spectrum: np.ndarray, order: float) -> float:
    return float(spectrum[np.argmin(np.abs(orders - order))])


def window_coefficient(k: int, n: int) -> float:
    """|c_k| of one planet's Hann window of width T_c/N (derived in the test module docstring).

    c_k = (1/2 pi) int_0^{2 pi/N} (1/2 - cos(N x)/2) e^{-ikx} dx, so |c_0| = 1/(2N),
    |c_{+-N}| = 1/(4N) and otherwise |c_k| = N^2 |sin(pi k/N)| / (2 pi |k| |k^2 - N^2|).
    """
    if k == 0:
        return 1.0 / (2 * n)
    if abs(k) == n:
        return 1.0 / (4 * n)
    return n**2 * abs(math.sin(math.pi * k / n)) / (2 * math.pi * abs(k) * abs(k * k - n * n))


def record(gearset: dict, revolutions: int = 12, **model: object):
    carrier_hz = 400.0 / gearset["ring_teeth"]
    return simulate_recording(scenario_with(
        gearset=gearset, faults=[], model={"convention": "physical", "fm_form": "phase", **model},
        sensor={"duration_s": revolutions / carrier_hz, "s_sun": 0.0, "s_ring": 1.0}),
        mesh_forces=True), carrier_hz


def test_mcfadden_smith_lines_only_at_multiples_of_n() -> None:
    """79/31/141, N = 4, sequentially phased, identical planets: the planets' contributions are
    time-shifted copies, so their sum cancels at every carrier order that is not a multiple of N."""
    rec, fc = record(SEQUENTIAL)
    orders, spec = line_amplitudes(rec.acceleration_m_s2, rec.sample_rate_hz, fc)
    whole = np.abs(orders - np.round(orders)) < 1e-6
    band = whole & (orders > 120) & (orders < 162)
    multiple = band & (np.round(orders) % 4 == 0)
    other = band & (np.round(orders) % 4 != 0)
    assert spec[other].max() < 1e-6 * spec[multiple].max()


@pytest.mark.parametrize("k", [-1, 3, -5, 7])
def test_mcfadden_smith_amplitudes_follow_the_window_coefficients(k: int) -> None:
    """The line at Z_r + k has N |c_k| times the ring mesh force's amplitude at Z_r, with k
    = -Z_r mod N (140, 144, 136, 148 for Z_r = 141)."""
    rec, fc = record(SEQUENTIAL)
    orders, spec = line_amplitudes(rec.acceleration_m_s2, rec.sample_rate_hz, fc)
    f_orders, f_spec = line_amplitudes(rec.mesh_forces_n["rp1"], rec.sample_rate_hz, fc)
    mesh_line = at(f_orders, f_spec, 141)
    assert at(orders, spec, 141 + k) == pytest.approx(4 * window_coefficient(k, 4) * mesh_line,
                                                      rel=0.01)


def test_case_i_sidebands_are_half_the_mesh_line() -> None:
    """80/30/140 in phase: sum of windows = 1/2 - cos(N w_c t)/2, so A(H_m +/- N)/A(H_m) = 1/2."""
    rec, fc = record({"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4})
    orders, spec = line_amplitudes(rec.acceleration_m_s2, rec.sample_rate_hz, fc)
    for side in (136, 144):
        assert at(orders, spec, side) / at(orders, spec, 140) == pytest.approx(0.5, rel=0.01)


def test_paper_convention_is_the_mirror_image_about_the_mesh_order() -> None:
    """Printed Eq. (10b) advances planet i's ring mesh by Z_r psi_i while Eq. (16) delays its
    window by psi_i: the line pattern about H_m is reflected (docs/conventions.md)."""
    gs = GearSet(**SEQUENTIAL)
    fc, n_rev, fs = 400.0 / 141, 8, 20000.0
    t = np.arange(int(round(n_rev / fc * fs))) / fs
    psi = gs.planet_angles_rad

    def spectrum(convention: str) -> tuple[np.ndarray, np.ndarray]:
        sign = 1.0 if convention == "paper" else -1.0
        f_rp = np.sin(2 * np.pi * 400.0 * t[None, :] + sign * 141 * psi[:, None])
        w = planet_windows(gs, t, fc, convention)
        return line_amplitudes(transducer_acceleration(np.zeros_like(f_rp), f_rp, w), fs, fc)

    orders, physical = spectrum("physical")
    _, paper = spectrum("paper")
    for offset in range(-8, 9):
        assert at(orders, paper, 141 + offset) == pytest.approx(
            at(orders, physical, 141 - offset), abs=1e-9)


def test_stationary_transducer_sees_the_weighted_sum_of_mesh_forces() -> None:
    """carrier_rotation = false: w_i = 1, a = sum_i (S_s F_spi + S_r F_rpi), no planet-pass lines."""
    rec = simulate_recording(scenario_with(
        sensor={"carrier_rotation": False, "s_sun": 0.3, "s_ring": 1.0, "duration_s": 1.05}),
        mesh_forces=True)
    f = rec.mesh_forces_n
    expected = sum(0.3 * (f[f"sp{i}"] - f[f"sp{i}"].mean()) + (f[f"rp{i}"] - f[f"rp{i}"].mean())
                   for i in range(1, 5))
    np.testing.assert_allclose(rec.acceleration_m_s2, expected, atol=1e-12)
    orders, spec = line_amplitudes(rec.acceleration_m_s2, rec.sample_rate_hz, 400.0 / 140)
    assert at(orders, spec, 136) < 1e-6 * at(orders, spec, 140)


def test_windows_of_equally_spaced_planets_tile_the_revolution() -> None:
    """Equal spacing: exactly one planet is in view at a time and the windows sum to a Hann train."""
    gs = GearSet(**SEQUENTIAL)
    t = np.linspace(0, 3.0, 4001)
    for convention in ("physical", "paper"):
        w = planet_windows(gs, t, 1.0, convention)
        np.testing.assert_allclose(w.sum(axis=0), 0.5 - 0.5 * np.cos(2 * np.pi * 4 * t), atol=1e-12)


def test_tachometer_rises_once_per_revolution() -> None:
    """The probe goes high at every whole revolution of its shaft and stays high 5 % of it."""
    fs, shaft = 50_000.0, 3.0
    t = np.arange(int(fs * 2.0)) / fs
    v = tachometer_signal(t, shaft)
    rising = np.flatnonzero((v[:-1] < 2.5) & (v[1:] >= 2.5))
    # The edge at t = 0 starts the record high; the next ones follow every 1/f.
    np.testing.assert_allclose(t[rising], np.arange(1, rising.size + 1) / shaft, atol=2 / fs)
    assert np.mean(v > 2.5) == pytest.approx(0.05, abs=0.002)


def test_noise_has_the_requested_rms_and_is_reproducible() -> None:
    """noise_rms_m_s2 adds white noise of that RMS; the same seed gives the same record."""
    def run(seed: int):
        return simulate_recording(scenario_with(
            sensor={"duration_s": 0.5, "noise_rms_m_s2": 2.0, "seed": seed}))
    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.acceleration_m_s2, b.acceleration_m_s2)
    clean = simulate_recording(scenario_with(sensor={"duration_s": 0.5})).acceleration_m_s2
    assert np.std(a.acceleration_m_s2 - clean) == pytest.approx(2.0, rel=0.02)
    assert not np.array_equal(a.acceleration_m_s2, c.acceleration_m_s2)


def test_tachometer_has_two_levels_only() -> None:
    """A probe is either high or low: nothing below 0 V or above the high level."""
    t = np.arange(100_000) / 50_000.0
    v = tachometer_signal(t, 3.0)
    assert v.min() >= -1e-9 and v.max() <= 5.0 + 1e-9
    assert np.mean((v > 0.1) & (v < 4.9)) < 0.002


def test_encoder_rises_at_every_pulse_pitch_and_is_high_half_of_it() -> None:
    """A 60-pulse encoder on a 3 Hz shaft: a rising edge every 1/180 s (shaft angle k/60) and a
    square wave, high half of each pitch."""
    fs = 50_000.0
    t = np.arange(int(fs * 1.0)) / fs
    v = tachometer_signal(t, 3.0, pulses_per_revolution=60)
    rising = np.flatnonzero((v[:-1] < 2.5) & (v[1:] >= 2.5))
    np.testing.assert_allclose(t[rising], np.arange(1, rising.size + 1) / 180.0, atol=2 / fs)
    assert rising.size == 179
    assert np.mean(v > 2.5) == pytest.approx(0.5, abs=0.01)


def _physical(**sensor: object):
    return scenario_with(model={"convention": "physical", "fm_form": "phase"}, faults=[],
                         sensor={"duration_s": 1.5, **sensor})


def test_carrier_pulse_comes_planet1_offset_before_planet_1_enters_the_view() -> None:
    """planet1_offset_deg = 137: the pulse comes at carrier angle -137 deg, planet 1 entering
    the view at 0 (t = 0). The diagnosis's angle is 0 at the pulse and its windows are at
    ``theta - offset`` (PlanetView): on the record's own tachometer they are the simulator's."""
    scenario = _physical(planet1_offset_deg=137.0)
    rec = simulate_recording(scenario)
    carrier_hz = 400.0 / 140.0
    pulses = detect_pulses(rec.tachometer_v, rec.sample_rate_hz)
    angle_deg = np.mod(360.0 * carrier_hz * pulses, 360.0)
    np.testing.assert_allclose(angle_deg, 360.0 - 137.0, atol=0.01)
    t = rec.time_s
    theta = shaft_angle_from_tachometer(rec.tachometer_v, rec.sample_rate_hz).angle_rev(t)
    inside = (t > pulses[0]) & (t < pulses[-1])
    seen = PlanetView(scenario.gearset.planet_angles_rad, 137.0 / 360.0).windows(theta[inside])
    simulated = planet_windows(scenario.gearset, t[inside], carrier_hz)
    np.testing.assert_allclose(seen, simulated, atol=2e-3)


def test_input_shaft_tachometer_turns_with_the_sun() -> None:
    """tachometer_shaft = "input" on a ring-fixed set is the sun's shaft: its pulses come at
    1 + Z_r/Z_s = 2.75 times the carrier's 2.857 Hz, 7.857 Hz; the ground truth says "sun"."""
    rec = simulate_recording(_physical(tachometer_shaft="input"))
    pulses = detect_pulses(rec.tachometer_v, rec.sample_rate_hz)
    np.testing.assert_allclose(np.diff(pulses), 140.0 / (400.0 * 2.75), rtol=1e-4)
    truth = rec.ground_truth["tachometer"]
    assert truth["member"] == "sun" and truth["shaft_hz"] == pytest.approx(400.0 / 140.0 * 2.75)


def test_ground_truth_names_the_member_pulses_and_offset() -> None:
    """The ground truth resolves "output" to the member (the carrier of a ring-fixed set) and
    keeps the pulse count and the offset, what the diagnosis reads from a record."""
    truth = ground_truth(_physical(tachometer_shaft="output", tachometer_pulses_per_revolution=60,
                                   planet1_offset_deg=12.5))["tachometer"]
    assert truth == {"member": "carrier", "pulses_per_revolution": 60,
                     "shaft_hz": pytest.approx(400.0 / 140.0), "planet1_offset_deg": 12.5}


@pytest.mark.parametrize(("fixed", "shaft", "member"), [
    ("ring", None, "carrier"), ("ring", "input", "sun"), ("sun", "input", "ring"),
    ("sun", "output", "carrier"), ("carrier", None, "sun"), ("carrier", "output", "ring"),
    ("ring", "planet", "planet")])
def test_shaft_names_resolve_to_the_members_that_turn(fixed: str, shaft: str | None,
                                                      member: str) -> None:
    """"input" is the driven-in member (the sun, or the ring when the sun is held), "output" the
    other turning one; the default is the reference shaft, the input when the carrier is held."""
    data = paper_fig04_dict()
    data["gearset"]["fixed"] = fixed
    gs = scenario_from_dict(data).gearset
    speeds = member_speeds(gs, scenario_from_dict(data).operating)
    name, hz = tachometer_shaft(gs, speeds, shaft)
    assert name == member and hz == pytest.approx(abs(getattr(speeds, f"{member}_hz"))) and hz > 0
