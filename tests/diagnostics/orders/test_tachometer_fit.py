"""The shaft angle is a fit of the pulse times, which are measurements: sampled edges are timed
only to the sample grid (hard edges: +/- half a sample), so an angle through every pulse would
carry that error as a phase modulation of every order."""

from __future__ import annotations

import numpy as np
import pytest

from diagnostics.orders.tachometer import _angle_through_pulses, shaft_angle_from_tachometer


def probe(fs: float, speed_hz: float, revs: float, *, ppr: int = 1, drift: float = 0.0,
          ramp_samples: float = 0.0, duty: float = 0.05):
    """A tachometer channel built from the true shaft angle, and that angle (rev).

    Hard edges (``ramp_samples = 0``): a sample is high iff the shaft angle at its instant lies
    inside a pulse's angular interval ``[k, k + duty) / ppr``. A soft edge rises linearly over
    ``ramp_samples`` samples around the instant the angle reaches ``k / ppr``. The speed ramps
    linearly by ``drift`` (a fraction) over the record.
    """
    n = int(revs / speed_hz * fs)
    t = np.arange(n) / fs
    span = n / fs
    theta = speed_hz * (t + drift * (t**2 / (2 * span) - t / 2))
    phase = np.mod(theta * ppr, 1.0)                       # pulse periods since the last mark
    if ramp_samples == 0.0:
        x = np.where(phase < duty, 5.0, 0.0)
    else:
        dt = (phase - np.where(phase > 0.5, 1.0, 0.0)) / (ppr * speed_hz)   # s from the mark
        up = np.clip(dt * fs / ramp_samples + 0.5, 0.0, 1.0)
        down = np.clip((duty / (ppr * speed_hz) - dt) * fs / ramp_samples + 0.5, 0.0, 1.0)
        x = 5.0 * np.minimum(up, down)
    return t, theta, x


def errors(fs, speed_hz, revs, **kw):
    """RMS angle error about its mean (rad) of the fit and of the through-every-pulse PCHIP,
    over the pulses' span, and the fit's own estimate."""
    ppr = kw.get("ppr", 1)
    t, theta, x = probe(fs, speed_hz, revs, **kw)
    angle = shaft_angle_from_tachometer(x, fs, pulses_per_revolution=ppr)
    tp = angle.pulse_times_s
    inside = (t > tp[0]) & (t < tp[-1])
    truth = theta[inside] - np.round(np.interp(tp[0], t, theta) * ppr) / ppr
    new = np.std(angle.angle_rev(t[inside]) - truth) * 2 * np.pi
    through = _angle_through_pulses(tp, ppr, 1.0 / (ppr * np.diff(tp)))
    old = np.std(through(t[inside]) - truth) * 2 * np.pi
    return new, old, angle


#: (sample rate Hz, samples per turn), none a whole number; 60 turns.
HARD_CASES = [(12800.0, 4480.25), (25600.0, 8960.75), (51200.0, 17920.37), (20000.0, 1200.5),
              (12800.0, 4480.61), (51200.0, 6400.43)]


@pytest.mark.parametrize(("fs", "per_turn"), HARD_CASES)
def test_the_fit_averages_the_quantisation_of_hard_edges(fs, per_turn):
    """A TTL edge sharper than a sample is timed to +/- half a sample (RMS 1/sqrt(12)): through
    every pulse the angle carries that error; the fit averages the 60 pulses, so its error is
    at least 10 times smaller and below the white-noise bound of a 3-parameter fit through n
    pulses, sqrt(3 / n) / sqrt(12) sample of angle."""
    new, old, angle = errors(fs, fs / per_turn, 60)
    sample_rad = 2 * np.pi / per_turn
    assert old == pytest.approx(sample_rad / np.sqrt(12), rel=0.5)
    assert new * 10 <= old
    n = angle.pulse_times_s.size
    assert new <= np.sqrt(3 / n) * sample_rad / np.sqrt(12)
    assert angle.pulse_timing_error_s * fs == pytest.approx(1 / np.sqrt(12), rel=0.05)


@pytest.mark.parametrize(("fs", "per_turn"), [(12800.0, 4480.61), (51200.0, 6400.43),
                                              (12800.0, 4480.1), (25600.0, 8960.003)])
def test_the_reported_angle_error_matches_the_measured_one(fs, per_turn):
    """``angle_error_rms_rad`` is the fitted angle's RMS error (about its mean, rad) that the
    sampling leaves: within a factor 2 of the measured one, for quantisation patterns that
    beat fast (0.61 sample per turn) or slower than the record (0.003)."""
    new, _, angle = errors(fs, fs / per_turn, 60)
    assert new / 2 <= angle.angle_error_rms_rad <= 2 * new


def test_a_declared_or_scaled_angle_carries_its_error():
    """No pulses, no error; a shaft turning twice as fast has twice the angle error (rad) and
    half the extent in its own orders."""
    from diagnostics.orders.tachometer import angle_from_declared_speed

    assert angle_from_declared_speed(10.0, 1000, 1000.0).angle_error_rms_rad == 0.0
    _, _, angle = errors(12800.0, 12800.0 / 4480.61, 30)
    twice = angle.scaled(2.0)
    assert twice.angle_error_rms_rad == pytest.approx(2 * angle.angle_error_rms_rad)
    assert twice.angle_error_extent_orders == pytest.approx(angle.angle_error_extent_orders / 2)


@pytest.mark.parametrize("drift", [0.03, -0.05])
def test_a_speed_ramp_within_the_record_is_followed(drift):
    """A speed that ramps by a few % over 80 turns is followed: the fit's angle error stays at
    the level of the quantisation averaged over the pulses (under half the quantisation's RMS),
    well under the through-every-pulse interpolant's."""
    fs, per_turn = 25600.0, 6400.37
    new, old, _ = errors(fs, fs / per_turn, 80, drift=drift)
    sample_rad = 2 * np.pi / per_turn
    assert new <= 0.5 * sample_rad / np.sqrt(12)
    assert new * 2 <= old


@pytest.mark.parametrize("ramp", [1.0, 2.5, 5.0])
def test_soft_edges_are_fitted_too(ramp):
    """An edge rising over 1 to 5 samples is timed by its centroid to a few hundredths of a
    sample; the fit keeps the angle error under a tenth of a sample of angle, and reports a
    timing error well below the hard edge's."""
    fs, per_turn = 20000.0, 3000.37
    new, _, angle = errors(fs, fs / per_turn, 60, ramp_samples=ramp, drift=0.02)
    assert new <= 0.1 * 2 * np.pi / per_turn
    assert angle.pulse_timing_error_s * fs < 0.2


@pytest.mark.parametrize("ppr", [4, 60])
def test_encoders_average_many_pulses_per_knot(ppr):
    """An encoder of ``ppr`` hard-edged pulses per turn: the fit averages them all, its error at
    most the quantisation over sqrt(pulses / 3)."""
    fs, per_turn = 51200.0, 25600.37
    new, old, angle = errors(fs, fs / per_turn, 20, ppr=ppr, duty=0.5)
    n = angle.pulse_times_s.size
    assert new <= np.sqrt(3 / n) * 2 * np.pi / per_turn / np.sqrt(12) * 2
    assert new * 5 <= old
