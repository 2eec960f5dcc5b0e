"""Tests of the blind generator's physics against exact results of the paper and its notes.

The expected values come from the paper (Inalpolat & Kahraman 2010) and NOTES.md (case (i) of the
Hann window, the McFadden-Smith rule, the Willis orders), or from hand computations written out
here, never from the generator's own output.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import tomllib
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.optimize import brentq

from tests.oracles import blind_generator as bg

TWO_PI = 2.0 * math.pi


def make_spec(
    zs: int = 80,
    zp: int = 30,
    n_planets: int = 4,
    fixed: str = "ring",
    ticks: list[int] | None = None,
    window: dict[str, Any] | None = None,
    harmonics: int = 1,
    sun_amp: float = 0.0,
    fault: dict[str, Any] | None = None,
    n_samples: int = 20000,
    fs: float = 20000.0,
    carrier_hz: float = 5.0,
    tach: str | None = "carrier",
    edge: str = "hard",
) -> dict[str, Any]:
    """A hand-made case specification.

    Parameters
    ----------
    zs, zp : int
        Sun and planet teeth (``Z_r = Z_s + 2 Z_p``).
    n_planets : int
        Planets (equally spaced unless ``ticks``).
    fixed : str
        Held member.
    ticks : list of int, optional
        Planet positions on the assembly grid.
    window : dict, optional
        Window (default: Hann of width ``2 pi / N``, Eq. (16)).
    harmonics : int
        Mesh harmonics.
    sun_amp : float
        Sun-mesh amplitude of every harmonic (ring mesh: 1).
    fault : dict, optional
        Fault.
    n_samples : int
        Record length (samples).
    fs : float
        Sample rate (Hz).
    carrier_hz : float
        Carrier speed (Hz).
    tach : str or None
        Tachometer shaft.
    edge : str
        Tachometer edge.

    Returns
    -------
    dict
        Specification.
    """
    zr = zs + 2 * zp
    grid = zs + zr
    if ticks is None:
        assert grid % n_planets == 0
        ticks = [i * grid // n_planets for i in range(n_planets)]
    spec: dict[str, Any] = {
        "gearset": {
            "sun_teeth": zs,
            "planet_teeth": zp,
            "ring_teeth": zr,
            "fixed": fixed,
            "planet_ticks": ticks,
            "planet_angles_deg": [360.0 * k / grid for k in ticks],
            "equally_spaced": True,
        },
        "mesh": {
            "harmonics": harmonics,
            "ring_amp": [1.0] * harmonics,
            "ring_phase": [0.3] * harmonics,
            "sun_gain": sun_amp,
            "sun_amp": [sun_amp] * harmonics,
            "sun_phase": [1.1] * harmonics,
            "scale_m_s2": 1.0,
        },
        "window": window or {"shape": "hann", "width_factor": 1.0, "param": None},
        "fault": fault,
        "operating": {
            "carrier_hz": carrier_hz,
            "drift_linear": 0.0,
            "drift_sine": 0.0,
            "drift_cycles": 1,
            "drift_phase_rad": 0.0,
            "start_angle_rad": 0.0,
            "input_phase_rad": 0.0,
        },
        "sensor": {
            "sample_rate_hz": fs,
            "n_samples": n_samples,
            "snr_db": 20.0,
            "noise_rms_m_s2": 0.01,
            "noise_seed": 5,
            "tachometer": {
                "shaft": tach,
                "edge": edge if tach else None,
                "ramp_samples": 3.0 if edge == "soft" else None,
                "planet1_offset_deg": 33.0,
            },
        },
        "baseline": None,
    }
    return spec


def fault_of(
    kind: str,
    member: str,
    modulation: str = "am",
    planet: int | None = None,
    am_sun: float = 0.04,
    am_ring: float = 0.03,
    fm: float = 0.02,
    held: bool = False,
) -> dict[str, Any]:
    """A fault entry.

    Parameters
    ----------
    kind, member, modulation : str
        As in the generator.
    planet : int, optional
        Faulty planet (1-based).
    am_sun, am_ring : float
        AM depths.
    fm : float
        FM phase deviation (rad).
    held : bool
        The member is the held one.

    Returns
    -------
    dict
        Fault.
    """
    return {
        "kind": kind,
        "member": member,
        "planet": planet,
        "held": held,
        "modulation": modulation,
        "am_sun": am_sun,
        "am_ring": am_ring,
        "fm_rad": fm,
        "phase_rad": 0.7,
    }


def lines(spec: dict[str, Any], faulty: bool, r: int | None = None) -> tuple[np.ndarray, ...]:
    """Orders and magnitudes of the exact line spectrum.

    Parameters
    ----------
    spec : dict
        Specification.
    faulty : bool
        With the fault.
    r : int, optional
        Revolutions.

    Returns
    -------
    tuple
        Orders, complex amplitudes.
    """
    return bg.line_spectrum(spec, faulty, r)


def fault_lines(spec: dict[str, Any], rel: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Orders and magnitudes where the fault changes the spectrum (complex difference).

    Parameters
    ----------
    spec : dict
        Specification with a fault.
    rel : float
        Threshold relative to the largest change.

    Returns
    -------
    tuple
        Orders and |F - H| of the changed lines.
    """
    orders, f = lines(spec, True)
    _, h = lines(spec, False)
    d = np.abs(f - h)
    assert d.max() > 0.0, "the fault changes nothing"
    keep = d > rel * d.max()
    return orders[keep], d[keep]


# ---------------------------------------------------------------------------------------------
# Kinematics (NOTES: Willis relations)
# ---------------------------------------------------------------------------------------------
def test_willis_orders_of_the_paper_set() -> None:
    spec = make_spec()
    o = bg.relative_orders(spec["gearset"])
    # NOTES: ring fixed, H_m = Z_r, H_s/c = Z_r/Z_s, H_r/c = 1, H_p/c = Z_r/Z_p = 4.6667.
    assert o["mesh"] == 140
    assert o["sun"] == pytest.approx(1.75)
    assert o["ring"] == pytest.approx(1.0)
    assert o["planet"] == pytest.approx(140 / 30)
    assert bg.input_speed_ratio(spec["gearset"]) == pytest.approx(1 + 140 / 80)
    sun_fixed = make_spec(zs=50, zp=21, n_planets=2, fixed="sun")["gearset"]
    o = bg.relative_orders(sun_fixed)
    # Sun fixed: w_m = Z_s w_c, ring input at w_r / w_c = 1 + Z_s / Z_r.
    assert o["mesh"] == 50
    assert o["sun"] == pytest.approx(1.0)
    assert o["ring"] == pytest.approx(50 / 92)
    assert o["planet"] == pytest.approx(50 / 21)
    assert bg.input_speed_ratio(sun_fixed) == pytest.approx(1 + 50 / 92)


# ---------------------------------------------------------------------------------------------
# Carrier-rotation AM: case (i) and McFadden-Smith
# ---------------------------------------------------------------------------------------------
def test_case_i_hann_sidebands_are_half_the_mesh_line() -> None:
    # NOTES, case (i): identical in-phase planets (Z_s/N, Z_r/N integers), Hann of Eq. (16).
    spec = make_spec(harmonics=2, sun_amp=0.6)
    orders, amp = lines(spec, False)
    a = np.abs(amp)
    present = orders[a > 1e-9 * a.max()]
    expected = sorted({140 * ell + k for ell in (1, 2) for k in (-4, 0, 4)})
    assert present.tolist() == pytest.approx(expected)
    for ell in (1, 2):
        centre = a[np.argmin(np.abs(orders - 140 * ell))]
        for k in (-4, 4):
            side = a[np.argmin(np.abs(orders - (140 * ell + k)))]
            assert side / centre == pytest.approx(0.5, abs=1e-9)


@pytest.mark.parametrize(
    ("window", "fault"),
    [
        ({"shape": "tukey", "width_factor": 1.3, "param": 0.5}, None),
        ({"shape": "raised-cosine", "width_factor": 0.8, "param": 3.0}, None),
        (
            {"shape": "hann", "width_factor": 1.45, "param": None},
            fault_of("ring", "ring", "am+fm", held=True),
        ),
    ],
)
def test_mcfadden_smith_rule(window: dict[str, Any], fault: dict[str, Any] | None) -> None:
    # 31/17/65, N = 4: equally spaced (96/4 ticks), sequentially phased (Z_r/N = 16.25).
    spec = make_spec(zs=31, zp=17, window=window, harmonics=3, sun_amp=0.7, fault=fault)
    orders, amp = lines(spec, True)
    a = np.abs(amp)
    off = np.abs(np.round(orders) % 4) > 0
    assert a[off].max() < 1e-9 * a.max()
    assert a[~off].max() > 0.0
    # Control: the printed ("paper") convention, mesh phase + Z_r psi_i, breaks the rule.
    theta = TWO_PI * np.arange(4096) / 4096
    psi = bg.planet_angles_rad(spec["gearset"])
    x = sum(
        bg.window(np.mod(theta - p, TWO_PI), window, 4) * np.sin(65 * theta + 65 * p) for p in psi
    )
    c = np.abs(np.fft.rfft(x))
    assert c[np.arange(c.size) % 4 != 0].max() > 1e-3 * c.max()


def test_held_ring_runout_only_reshapes_the_planet_pass() -> None:
    # Held ring: the run-out is a function of each planet's position only -> no new orders for
    # equally spaced planets, but the line magnitudes change beyond a common gain.
    spec = make_spec(fault=fault_of("ring", "ring", "am", held=True, am_ring=0.05), sun_amp=0.5)
    orders, f = lines(spec, True)
    _, h = lines(spec, False)
    af, ah = np.abs(f), np.abs(h)
    assert af[np.round(orders) % 4 != 0].max() < 1e-9 * af.max()
    det = bg.detector_from_lines(f[1:], h[1:], 1e-3, 10000, remove_gain=True)
    assert det["shape_change_db"] > 20.0
    scaled = bg.detector_from_lines(1.07 * h[1:], h[1:], 1e-3, 10000, remove_gain=True)
    assert scaled["gain"] == pytest.approx(1.07)
    assert scaled["shape_change_db"] < -100.0
    assert np.all(orders[ah > 1e-9 * ah.max()] % 1 == 0)


# ---------------------------------------------------------------------------------------------
# Fault sideband orders from the Willis relations
# ---------------------------------------------------------------------------------------------
def _on_family(orders: np.ndarray, centres: list[float], step: Fraction, ks: list[int]) -> bool:
    """Whether every order is ``c + k step + n`` for a centre, a k in ``ks`` and an integer n."""
    for o in orders:
        ok = False
        for c in centres:
            for k in ks:
                rem = o - c - k * float(step)
                ok |= abs(rem - round(rem)) < 1e-9
        if not ok:
            return False
    return True


def test_planet_runout_sidebands_ring_fixed() -> None:
    # Planet spin relative to the carrier: H_p/c = Z_r / Z_p = 14/3; AM sidebands at
    # l Z_r +/- 14/3 + n (paper Section 3.1, with NOTES' exact 4.6667).
    spec = make_spec(harmonics=2, sun_amp=0.5, fault=fault_of("planet-own", "planet", planet=2))
    assert bg.ideal_revolutions(spec) == 3
    orders, d = fault_lines(spec)
    assert _on_family(orders, [140, 280], Fraction(14, 3), [-1, 1])
    assert not _on_family(orders, [140, 280], Fraction(14, 3), [0])
    frac = np.round(np.mod(orders, 1.0), 6)
    assert set(frac.tolist()) == {round(1 / 3, 6), round(2 / 3, 6)}
    # The strongest fault lines are near the paper's 135.333 and 144.667 (+/- the window).
    top = orders[np.argmax(d)]
    assert min(abs(top - 140 + 14 / 3), abs(top - 140 - 14 / 3)) <= 8
    # FM adds k = +/-2, +/-3, ...: 3 H_p/c = 14 lands on integer orders (NOTES).
    spec_fm = make_spec(fault=fault_of("planet-own", "planet", "fm", planet=1, fm=0.2))
    orders_fm, _ = fault_lines(spec_fm, rel=1e-6)
    assert _on_family(orders_fm, [140], Fraction(14, 3), list(range(-6, 7)))
    assert np.any(np.abs(np.mod(orders_fm, 1.0)) < 1e-9)


def test_central_gear_runout_sidebands() -> None:
    # Sun run-out, ring fixed 50/21/92: H_s/c = Z_r/Z_s = 46/25 = 1.84.
    spec = make_spec(zs=50, zp=21, n_planets=2, sun_amp=0.7, fault=fault_of("sun", "sun"))
    assert bg.ideal_revolutions(spec) == 25
    orders, _ = fault_lines(spec)
    assert _on_family(orders, [92], Fraction(92, 50), [-1, 1])
    assert set(np.round(np.mod(orders, 1), 6).tolist()) == {0.84, 0.16}
    # Ring run-out, sun fixed: the ring turns Z_s/Z_r = 25/46 relative to the carrier, mesh Z_s.
    spec = make_spec(zs=50, zp=21, n_planets=2, fixed="sun", fault=fault_of("ring", "ring"))
    assert bg.ideal_revolutions(spec) == 46
    orders, _ = fault_lines(spec)
    assert _on_family(orders, [50], Fraction(25, 46), [-1, 1])
    assert not _on_family(orders, [50], Fraction(25, 46), [0])


def test_torque_shared_planet_runout() -> None:
    # sum_i beta_i exp(-j a psi_i) = 0 for a = 0 (mod N), beta N/(N-1) otherwise, so the shared
    # family is the single planet's family with the lines a = 0 (mod N) gone and the others
    # N/(N-1) times larger. Sun-mesh AM only (the own fault's ring mesh would carry + pi).
    own = make_spec(fault=fault_of("planet-own", "planet", planet=3, am_ring=0.0), sun_amp=0.8)
    shared = copy.deepcopy(own)
    shared["fault"]["kind"] = "planet-torque"
    orders, f_own = lines(own, True)
    _, f_sh = lines(shared, True)
    _, h = lines(own, False)
    d_own, d_sh = np.abs(f_own - h), np.abs(f_sh - h)
    big = d_own > 1e-4 * d_own.max()
    # Carrier order a of the window/mesh product under each sideband: order -/+ H_p/c.
    a = np.where(np.isclose(orders[big] % 1, 2 / 3), orders[big] - 14 / 3, orders[big] + 14 / 3)
    a = np.round(a).astype(int)
    ratio = d_sh[big] / d_own[big]
    multiple = (a - 140) % 4 == 0
    assert np.all(ratio[multiple] < 1e-6) and multiple.any()
    assert ratio[~multiple] == pytest.approx(4 / 3, rel=1e-6)


# ---------------------------------------------------------------------------------------------
# Ideal detector against a hand computation
# ---------------------------------------------------------------------------------------------
def test_ideal_detector_hand_computation() -> None:
    # One Hann window of width 2 pi/N per turn has Fourier coefficients c_n with c_0 = 1/(2N) the
    # largest and sum |c_n|^2 = (1/2 pi) int w^2 = 3/(8N). Planet 1's ring-mesh AM of depth beta
    # gives lines of amplitude (beta/2)|c_n| on each side of Z_r: max line scale beta/(4N), total
    # power scale^2 beta^2 3/(16N); per-bin noise amplitude 2 sigma/sqrt(n).
    beta, scale, n_pl = 0.04, 2.5, 4
    spec = make_spec(fault=fault_of("planet-own", "planet", planet=1, am_sun=0.0, am_ring=beta))
    spec["mesh"]["scale_m_s2"] = scale
    spec["sensor"]["n_samples"] = 200000
    spec["sensor"]["snr_db"] = 20.0
    ideal = bg.ideal_detector(spec)
    sigma = ideal["noise_rms_m_s2"]
    a_n = 2 * sigma / math.sqrt(200000)
    assert ideal["ideal_line_db"] == pytest.approx(
        20 * math.log10(scale * beta / (4 * n_pl) / a_n), abs=1e-3
    )
    assert ideal["ideal_family_db"] == pytest.approx(
        10 * math.log10(scale**2 * beta**2 * 3 / (16 * n_pl) / a_n**2), abs=1e-3
    )
    # Signal RMS: the healthy signal is sin(140 theta + p) (0.5 - 0.5 cos 4 theta), mean square
    # 1/2 (1/4 + 2 (1/4)^2 ... ) = (0.5^2 + 2 * 0.25^2) / 2 = 3/16, plus the fault's power.
    ms = scale**2 * 3 / 16 + scale**2 * beta**2 * 3 / (16 * n_pl) / 2
    assert ideal["signal_rms_m_s2"] == pytest.approx(math.sqrt(ms), rel=1e-9)
    assert sigma == pytest.approx(math.sqrt(ms) / 10.0, rel=1e-9)


def test_detector_from_lines_by_hand() -> None:
    f = np.array([1.0, 0.1j, 0.5])
    h = np.array([1.0, 0.0, 0.5])
    det = bg.detector_from_lines(f, h, noise_rms=0.5, n_samples=10000, remove_gain=False)
    a_n = 2 * 0.5 / 100
    assert det["noise_bin_amplitude"] == pytest.approx(0.01)
    assert det["ideal_line_db"] == pytest.approx(20 * math.log10(0.1 / a_n))  # 20 dB
    assert det["ideal_family_db"] == pytest.approx(20.0)
    held = bg.detector_from_lines(
        np.array([2.0, 1.0]), np.array([1.0, 1.0]), 0.5, 10000, remove_gain=True
    )
    # g = (2 + 1)/2 = 1.5; residuals 0.5, -0.5; max 0.5 -> 20 log10(50), power 0.5/1e-4.
    assert held["gain"] == pytest.approx(1.5)
    assert held["ideal_line_db"] == pytest.approx(20 * math.log10(50))
    assert held["shape_change_db"] == pytest.approx(10 * math.log10(0.5 / 1e-4))


# ---------------------------------------------------------------------------------------------
# Tachometer, offset, files
# ---------------------------------------------------------------------------------------------
def test_hard_tachometer_edges_are_quantised_to_samples() -> None:
    # Edge times solved independently from the continuous carrier angle: each edge must show up
    # at the first sample at or after it, and nowhere else (sub-sample timing lost).
    spec = make_spec(n_samples=60000, fs=12345.0, carrier_hz=7.3)
    spec["operating"].update(drift_linear=0.02, drift_sine=0.01, drift_cycles=2, start_angle_rad=1)
    ch = bg.synthesize(spec, noise=False)
    v, t = ch["tachometer"], ch["time_s"]
    fs = spec["sensor"]["sample_rate_hz"]
    assert set(np.unique(v).tolist()) <= {0.0, 5.0}
    off = math.radians(33.0)
    duration = spec["sensor"]["n_samples"] / fs
    op = spec["operating"]

    def angle(x: float, target: float) -> float:
        return float(bg.carrier_angle(np.array([x]), op, duration)[0]) + off - target

    a_start, a_end = angle(0.0, 0.0), angle(t[-1], 0.0)
    expected = {}
    for m in range(int(a_start // TWO_PI) - 1, int(a_end // TWO_PI) + 2):
        for target, level in ((m * TWO_PI, 5.0), (m * TWO_PI + 0.05 * TWO_PI, 0.0)):
            if a_start < target <= a_end:
                te = brentq(angle, 0.0, t[-1], args=(target,), xtol=1e-13)
                expected[math.ceil(te * fs - 1e-9)] = level
    changes = np.flatnonzero(np.diff(v) != 0) + 1
    assert len(expected) > 20
    assert sorted(expected) == changes.tolist()
    for k, level in expected.items():
        assert v[k] == level


def test_soft_tachometer_crosses_half_level_at_the_edge() -> None:
    spec = make_spec(n_samples=40000, fs=20000.0, carrier_hz=9.1, edge="soft")
    ch = bg.synthesize(spec, noise=False)
    v, theta = ch["tachometer"], ch["theta"]
    off = math.radians(33.0)
    per_sample = TWO_PI * 9.1 / 20000.0
    ks = np.flatnonzero((v[:-1] < 2.5) & (v[1:] >= 2.5))
    assert ks.size >= 15
    for k in ks:
        frac = (2.5 - v[k]) / (v[k + 1] - v[k])
        edge_angle = theta[k] + off + frac * per_sample
        rem = edge_angle / TWO_PI - round(edge_angle / TWO_PI)
        assert abs(rem * TWO_PI / per_sample) < 1e-6


def test_planet1_enters_the_view_offset_after_the_pulse() -> None:
    # The fault of planet 1 is seen only while planet 1 is in view: its difference signal starts
    # planet1_offset_deg of carrier rotation after each rising tachometer edge.
    n_pl = 3
    spec = make_spec(
        zs=30,
        zp=15,
        n_planets=n_pl,
        fs=20000.0,
        carrier_hz=4.0,
        n_samples=30000,
        window={"shape": "hann", "width_factor": 0.8, "param": None},
        fault=fault_of("planet-own", "planet", planet=1, am_sun=0.0, am_ring=0.5),
    )
    ch = bg.synthesize(spec, noise=False)
    diff = ch["acceleration"] - bg.machine_signal(ch["theta"], spec, faulty=False)
    v = ch["tachometer"]
    rises = np.flatnonzero((v[:-1] == 0) & (v[1:] > 0)) + 1
    per_sample = math.degrees(TWO_PI * 4.0 / 20000.0)
    for r in rises[:-1]:
        start = r + np.flatnonzero(np.abs(diff[r:]) > 1e-12)[0]
        assert (start - r) * per_sample == pytest.approx(33.0, abs=2 * per_sample)


def test_files_header_toml_and_truth(tmp_path: Path) -> None:
    spec = make_spec(n_samples=4000, fault=fault_of("planet-own", "planet", planet=2))
    spec["ideal"] = bg.ideal_detector(spec)
    spec["sensor"]["noise_rms_m_s2"] = spec["ideal"]["noise_rms_m_s2"]
    truth = bg.write_case(spec, tmp_path / "c")
    with open(tmp_path / "c" / "record.csv") as fh:
        assert next(csv.reader(fh)) == ["time_s", "acceleration_m_s2", "tachometer_v"]
    data = np.loadtxt(tmp_path / "c" / "record.csv", delimiter=",", skiprows=1)
    assert data.shape == (4000, 3)
    assert np.allclose(np.diff(data[:, 0]), 1 / 20000.0, atol=1e-9)
    g = tomllib.loads((tmp_path / "c" / "gearset.toml").read_text())
    assert g["operating"]["mesh_frequency_hz"] == pytest.approx(140 * 5.0)
    assert g["gearset"]["planet_angles_deg"] == [0.0, 90.0, 180.0, 270.0]
    assert g["sensor"]["planet1_offset_deg"] == 33.0
    assert "tachometer_shaft" not in g["sensor"]
    stored = json.loads((tmp_path / "c" / "truth.json").read_text())
    assert stored == json.loads(json.dumps(truth))
    assert truth["members"] == [{"member": "planet", "planet": 2}]
    assert truth["visible"] == (truth["ideal_line_db"] >= 12 or truth["ideal_family_db"] >= 20)
    spec2 = copy.deepcopy(spec)
    spec2["sensor"]["tachometer"].update(shaft=None, edge=None)
    bg.write_case(spec2, tmp_path / "d")
    with open(tmp_path / "d" / "record.csv") as fh:
        assert next(csv.reader(fh)) == ["time_s", "acceleration_m_s2"]
    g = tomllib.loads((tmp_path / "d" / "gearset.toml").read_text())
    assert "planet1_offset_deg" not in g["sensor"]


# ---------------------------------------------------------------------------------------------
# Determinism, noise seed, gain, populations
# ---------------------------------------------------------------------------------------------
def test_draws_are_deterministic_and_independent_of_count() -> None:
    a = bg.draw_cases("mixed", 11, 3)
    b = bg.draw_cases("mixed", 11, 5)
    assert a == b[:3]
    assert bg.draw_cases("mixed", 12, 3) != a
    json.dumps(a)


def _short_case(population: str, seed: int) -> dict[str, Any]:
    """The shortest of a few drawn cases of a population (keeps file tests fast)."""
    cases = bg.draw_cases(population, seed, 6)
    return min(cases, key=lambda c: c["sensor"]["n_samples"])


def test_noise_seed_changes_only_the_noise_and_gain_scales_the_record(tmp_path: Path) -> None:
    spec = _short_case("baseline-pairs", 3)
    t1 = bg.write_case(spec, tmp_path / "a", noise_seed=1)
    t2 = bg.write_case(spec, tmp_path / "b", noise_seed=2)
    t3 = bg.write_case(spec, tmp_path / "c", noise_seed=1, gain=2.0)
    ra, rb, rc = (np.loadtxt(tmp_path / x / "record.csv", delimiter=",", skiprows=1) for x in "abc")
    ba, bb, bc = (
        np.loadtxt(tmp_path / x / "baseline.csv", delimiter=",", skiprows=1) for x in "abc"
    )
    sigma = spec["sensor"]["noise_rms_m_s2"]
    clean = bg.synthesize(spec, noise=False)["acceleration"]
    assert np.std(ra[:, 1] - clean) == pytest.approx(sigma, rel=0.05)
    assert np.std(ra[:, 1] - rb[:, 1]) == pytest.approx(sigma * math.sqrt(2), rel=0.05)
    if ra.shape[1] == 3:
        assert np.array_equal(ra[:, 2], rb[:, 2])
    assert np.array_equal(ra[:, 0], rb[:, 0])
    assert np.std(ba[:, 1] - bb[:, 1]) > 0
    diff = {k for k in t1 if t1[k] != t2[k]}
    assert diff == {"noise_seed"}
    assert np.allclose(rc[:, 1], 2.0 * ra[:, 1], rtol=1e-7, atol=1e-12)
    assert np.array_equal(bc, ba)
    assert t3["noise_rms_m_s2"] == pytest.approx(2 * t1["noise_rms_m_s2"])
    assert t3["baseline_gain_ratio"] == pytest.approx(t1["baseline_gain_ratio"] / 2)
    assert 0.85 <= t1["baseline_gain_ratio"] <= 1.15
    assert 0.98 <= t1["baseline_speed_ratio"] <= 1.02
    # Same machine: the baseline's RMS over the record's is the gain ratio (same SNR).
    rms_ratio = np.std(ba[:, 1]) / np.std(ra[:, 1])
    assert rms_ratio == pytest.approx(t1["baseline_gain_ratio"], rel=0.05)


def test_tach_healthy_population() -> None:
    for spec in bg.draw_cases("tach-healthy", 4, 8):
        fs = spec["sensor"]["sample_rate_hz"]
        per_turn = fs / spec["operating"]["carrier_hz"]
        assert abs(per_turn - round(per_turn)) > 0.01
        assert 12800 <= fs <= 51200
        assert spec["fault"] is None and spec["baseline"] is None
        assert spec["sensor"]["tachometer"]["shaft"] == "carrier"
        assert spec["sensor"]["tachometer"]["edge"] == "hard"


def test_held_and_strong_populations() -> None:
    for spec in bg.draw_cases("held", 2, 3):
        assert spec["fault"]["held"] and spec["fault"]["member"] == spec["gearset"]["fixed"]
        assert spec["ideal"]["shape_change_db"] >= 15
        assert 0.9 <= spec["baseline"]["gain_ratio"] <= 1.1
    for spec in bg.draw_cases("strong", 2, 3):
        assert spec["fault"] is not None
        assert spec["ideal"]["family_db"] >= 40
        assert (spec["baseline"] is not None) == spec["fault"]["held"]


def test_mixed_population_limits() -> None:
    for spec in bg.draw_cases("mixed", 9, 12):
        g = spec["gearset"]
        assert g["ring_teeth"] == g["sun_teeth"] + 2 * g["planet_teeth"]
        assert 40 <= bg.relative_orders(g)["mesh"] <= 170
        assert 3 <= len(g["planet_ticks"]) <= 6
        n, fs = spec["sensor"]["n_samples"], spec["sensor"]["sample_rate_hz"]
        assert n <= bg.MAX_SAMPLES and n / fs <= bg.MAX_DURATION_S + 1e-9
        if spec["fault"] is not None and spec["fault"]["held"]:
            assert spec["baseline"] is not None
