"""Pulse detection, clean-up, shaft angle and speed from a tachometer channel."""

from __future__ import annotations

import numpy as np
import pytest

from diagnostics.errors import InputError, InsufficientDataError
from diagnostics.orders.tachometer import (
    angle_from_declared_speed,
    detect_pulses,
    resolve_shaft_angle,
    shaft_angle_from_pulses,
    shaft_angle_from_tachometer,
)

FS = 10_000.0


def drifting_angle(v0: float, drift: float, duration: float, fs: float = FS):
    """Time axis and exact angle (rev) of a shaft whose speed rises linearly by ``drift``."""
    t = np.arange(int(round(duration * fs))) / fs
    acc = v0 * drift / duration
    return t, v0 * t + 0.5 * acc * t**2, acc


def pulse_times_of(v0: float, acc: float, revs: np.ndarray) -> np.ndarray:
    """Exact instants at which the integrated angle reaches whole revolutions."""
    if acc == 0:
        return revs / v0
    return (-v0 + np.sqrt(v0**2 + 2 * acc * revs)) / acc


def tachometer_channel(t: np.ndarray, times: np.ndarray, *, high: float = 5.0,
                       rise_s: float = 2.5 / FS, width_s: float = 0.004) -> np.ndarray:
    """Trapezoidal pulses (finite rise time, as a real sensor) starting at ``times``."""
    x = np.zeros_like(t)
    for tp in times:
        sl = slice(max(0, int((tp - rise_s) * FS) - 1), int((tp + width_s + rise_s) * FS) + 2)
        tt = t[sl]
        x[sl] += high * np.clip((tt - tp) / rise_s + 0.5, 0, 1) * \
            np.clip((tp + width_s - tt) / rise_s + 0.5, 0, 1)
    return x


def test_rising_edges_are_located_to_a_fraction_of_a_sample():
    """The centroid of a ramp-like edge's rises recovers its time between samples, to 0.05
    sample even for a ramp with hard corners (not band-limited: the worst case of the centroid,
    which a smooth edge does 500 times better, next test); whole-sample edge times would jitter
    the angle by up to half a sample."""
    t = np.arange(int(FS)) / FS
    true = np.array([0.10003, 0.31237, 0.52391, 0.80004])
    found = detect_pulses(tachometer_channel(t, true), FS)
    assert found == pytest.approx(true, abs=0.05 / FS)


def test_a_smooth_edge_is_located_without_a_bias_that_repeats_with_its_sample_phase():
    """A logistic edge of 2.5 samples, the simulator's probe: wherever it falls between samples,
    its time is found within 1e-3 sample. The linear interpolation of the mid-level crossing is
    off by up to 0.019 sample depending on that phase, and at a constant speed the phase
    recurs every few pulses: a periodic timing error, i.e. a phase modulation at fractional
    orders, which reads as a false sideband family."""
    t = np.arange(4000) / FS
    true = 0.01 + np.arange(40) * (0.0099 + 1.0 / (40 * FS))   # 40 sub-sample phases
    scale = 2.5 / 4 / FS
    u = (t[:, None] - true[None, :]) / scale
    x = 5.0 * np.sum(0.5 * (1 + np.tanh(0.5 * u)) - 0.5 * (1 + np.tanh(0.5 * (u - 0.004 / scale))),
                     axis=1)
    found = detect_pulses(x, FS)
    assert np.max(np.abs(found - true)) * FS < 1e-3


def test_hysteresis_ignores_noise_chatter_on_edges():
    """Noise of +/- 10 % of the pulse height on a slow edge makes the signal cross the mid level
    several times per edge; the hysteresis band (30-70 %) turns each edge into one pulse."""
    rng = np.random.default_rng(3)
    t = np.arange(int(FS)) / FS
    true = np.arange(0.05, 1.0, 0.1)
    x = tachometer_channel(t, true, rise_s=20 / FS) + rng.uniform(-0.5, 0.5, t.size)
    mid_crossings = np.count_nonzero((x[:-1] < 2.5) & (x[1:] >= 2.5))
    assert mid_crossings > true.size  # a plain level trigger would over-count
    found = detect_pulses(x, FS)
    assert found.size == true.size
    assert found == pytest.approx(true, abs=5 / FS)


def test_falling_edges_can_mark_the_pulses():
    """Some sensors pull the line low at the mark; edge='falling' times those edges."""
    t = np.arange(int(FS)) / FS
    true = np.array([0.2, 0.4, 0.6])
    x = 5.0 - tachometer_channel(t, true)
    assert detect_pulses(x, FS, edge="falling") == pytest.approx(true, abs=0.02 / FS)


def test_speed_survives_ten_percent_missing_pulses_and_spikes():
    """A dirty optical tape drops pulses and electrical interference adds spikes: intervals
    that are a whole multiple of the local median get filled pulses, intervals much shorter
    than it lose the spurious pulse, so the speed stays within 0.5 % of the true drifting one."""
    rng = np.random.default_rng(7)
    v0, drift, duration = 20.0, 0.03, 10.0
    t, theta, acc = drifting_angle(v0, drift, duration)
    revs = np.arange(1, int(theta[-1]) + 1)
    true_times = pulse_times_of(v0, acc, revs)
    missing = rng.choice(np.arange(1, revs.size - 1), size=revs.size // 10, replace=False)
    x = tachometer_channel(t, np.delete(true_times, missing))
    for s in rng.uniform(0.05, duration - 0.05, size=revs.size // 10):
        i = int(s * FS)
        x[i:i + 2] = 5.0
    x += rng.normal(0.0, 0.05, t.size)

    angle = shaft_angle_from_tachometer(x, FS)

    assert angle.n_filled >= missing.size
    assert angle.n_rejected > 0
    prof = angle.speed_profile()
    truth = v0 + acc * prof.times_s
    assert np.max(np.abs(prof.instantaneous_hz / truth - 1.0)) < 0.005
    assert np.max(np.abs(angle.speed_hz(t) / (v0 + acc * t) - 1.0)) < 0.005


def test_pulses_per_revolution_scales_the_angle():
    """With four marks per revolution every pulse is a quarter revolution."""
    times = np.arange(0.0, 2.0, 0.025)  # 10 rev/s, 4 pulses/rev
    angle = shaft_angle_from_pulses(times, pulses_per_revolution=4)
    assert angle.angle_rev(times[8]) == pytest.approx(2.0)
    assert angle.speed_hz(1.0) == pytest.approx(10.0)


def test_angle_between_pulses_follows_a_linear_speed_ramp():
    """The monotone cubic through once-per-revolution pulses reproduces the quadratic angle of a
    3 % speed ramp to well under 1e-4 rev, which keeps the phase of order 140 within 0.1 rad."""
    v0, acc = 10.0, 0.15
    times = pulse_times_of(v0, acc, np.arange(0, 21, dtype=float))
    angle = shaft_angle_from_pulses(times)
    t = np.linspace(times[0], times[-1], 5000)
    exact = v0 * t + 0.5 * acc * t**2
    assert np.max(np.abs(angle.angle_rev(t) - exact)) < 1e-4


def test_declared_speed_gives_a_linear_angle():
    """Without a tachometer the angle is speed times time from the first sample."""
    angle = angle_from_declared_speed(12.5, 1000, 1000.0)
    assert angle.source == "declared"
    assert angle.angle_rev(np.array([0.0, 0.4])) == pytest.approx([0.0, 5.0])
    assert angle.revolutions == pytest.approx(12.5 * 0.999)


def test_flat_channel_fails_with_a_way_out():
    """A disconnected tachometer reads a constant: no pulses, and the message says to check
    the channel or declare the speed."""
    with pytest.raises(InputError, match="flat.*declare the shaft speed"):
        shaft_angle_from_tachometer(np.full(1000, 0.2), FS)


def test_noise_only_channel_fails():
    """Noise without pulses has no two distinct levels; counting its wiggles would invent a
    speed."""
    noise = np.random.default_rng(0).normal(0.0, 1.0, 5000)
    with pytest.raises(InputError, match="no clear two-level pulse train"):
        shaft_angle_from_tachometer(noise, FS)


def test_fewer_than_three_pulses_fails_with_needed_length():
    """Two pulses give one interval, not a speed profile; the message asks for a longer record."""
    t = np.arange(int(0.25 * FS)) / FS
    x = tachometer_channel(t, np.array([0.05, 0.15]))
    with pytest.raises(InsufficientDataError, match="at least 3.*record longer"):
        shaft_angle_from_tachometer(x, FS)


def test_no_speed_information_fails_naming_both_sources():
    """Order analysis needs a tachometer or a declared speed; with neither the error names both."""
    with pytest.raises(InputError, match="no speed information.*tachometer.*input_speed_rpm"):
        resolve_shaft_angle(1000, FS)


def test_unusable_tachometer_falls_back_to_declared_speed():
    """A dead tachometer with a declared speed still gives an angle, and says so."""
    angle = resolve_shaft_angle(1000, FS, tachometer=np.zeros(1000), speed_hz=10.0)
    assert angle.source == "declared"
    assert "tachometer channel unusable" in angle.warnings[0]


def test_levels_and_edges_are_those_of_the_array_formulas():
    """The compiled pulse detection gives exactly what the numpy formulas of the docstrings give
    (medians of the two halves, hysteresis transitions, last mid-reference crossing)."""
    from diagnostics.orders.tachometer import state_levels

    rng = np.random.default_rng(11)
    t = np.arange(60_000) / FS
    x = 5.0 * ((t * 13.7) % 1.0 < 0.3) + rng.normal(0.0, 0.3, t.size)
    x[[500, 7000]] = [9.0, -3.0]
    for signal in (x, x[:-1]):
        lo, hi = signal.min(), signal.max()
        mid = 0.5 * (lo + hi)
        low_side = signal[signal < mid]
        low, high = np.median(low_side), np.median(signal[signal >= mid])
        assert state_levels(signal) == (low, high)
        assert np.median(np.abs(low_side - low)) > 0
    low, high = state_levels(x)
    span = high - low
    thr_lo, thr_hi, mid = low + 0.3 * span, low + 0.7 * span, low + 0.5 * span
    state = np.zeros(x.size, dtype=np.int8)
    state[x <= thr_lo] = -1
    state[x >= thr_hi] = 1
    idx = np.flatnonzero(state)
    s = state[idx]
    first_above = idx[np.flatnonzero((s[:-1] == -1) & (s[1:] == 1)) + 1]
    crossings = np.flatnonzero((x[:-1] < mid) & (x[1:] >= mid))
    j = crossings[np.searchsorted(crossings, first_above, side="left") - 1]
    want = np.array([_centroid(x, i, low, high) for i in j]) / FS
    np.testing.assert_allclose(detect_pulses(x, FS), want, rtol=0, atol=1e-12)


def _centroid(x: np.ndarray, j: int, low: float, high: float, half_span: int = 16) -> float:
    """The docstring's edge time: the first moment of the rises over the strictly rising run of
    samples through the crossing ``j``, from the state levels' reach, at most 16 each side."""
    a = j
    while a > 0 and j - a < half_span and x[a - 1] < x[a] and x[a] > low:
        a -= 1
    b = j + 1
    while b < x.size - 1 and b - j < half_span and x[b + 1] > x[b] and x[b] < high:
        b += 1
    rises = np.diff(x[a:b + 1])
    return float(np.sum((np.arange(a, b) + 0.5) * rises) / np.sum(rises))


def test_angle_is_the_pchip_of_the_fitted_instants_with_linear_ends():
    """The compiled angle evaluation gives PchipInterpolator's values through the fit's grid of
    (time, angle) points inside, and a linear continuation with a positive speed outside."""
    from scipy.interpolate import PchipInterpolator

    from diagnostics.orders.tachometer import _angle_from_fit, fit_pulse_times

    rng = np.random.default_rng(2)
    tp = np.cumsum(rng.uniform(0.09, 0.11, 40))
    angle = shaft_angle_from_pulses(tp, clean=False)
    fit = fit_pulse_times(tp, 1, 0.0, 2.0)
    made = _angle_from_fit(fit, 1)
    assert made is not None
    step = min(fit.knot_span_rev / 16.0, 0.25)
    theta = np.linspace(-1.0, fit.span_rev + 1.0, int(np.ceil((fit.span_rev + 2.0) / step)) + 1)
    grid_t = fit.time_s(theta)
    pchip = PchipInterpolator(grid_t, theta, extrapolate=True)
    t = np.concatenate([rng.uniform(grid_t[0], grid_t[-1], 2000), tp])
    np.testing.assert_allclose(angle.angle_rev(t), pchip(t), rtol=0, atol=1e-12)
    outside = np.array([grid_t[0] - 1.0, grid_t[-1] + 2.0])
    a = angle.angle_rev(outside)
    assert a[0] < -1.0 and a[1] > fit.span_rev + 1.0
    assert np.all(angle.speed_hz(np.linspace(0, tp[-1] + 1, 500)) > 0)
