"""What a strong line explains of its neighbours (families.spreading_power and its formulas) and
the noise statistics in log space, against hand computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics.attribution.families import spreading_power
from diagnostics.attribution.line_statistics import (
    drift_leakage,
    log10_noise_probability,
    noise_probability,
    phase_noise_spread,
    top_sum_log_survival,
    top_sum_survival,
)

R, S = 40, 256                          # revolutions, samples per revolution


def _peak_amplitudes(x: np.ndarray) -> np.ndarray:
    """Peak amplitude of the line on each DFT bin of a record of whole revolutions."""
    return 2.0 * np.abs(np.fft.rfft(x)) / x.size


def test_a_sinusoidal_phase_error_puts_a2_h2_sigma2_over_2_in_each_sideband() -> None:
    """``A cos(2 pi h theta + h a sin(2 pi f theta))``: sidebands ``A J1(h a) ~ A h a / 2`` at
    ``h +/- f``, so ``A^2 h^2 sigma^2 / 2`` per side with ``sigma = a / sqrt 2``; the formula's
    total over one bin is the two sides together."""
    amplitude, h, f, a = 0.8, 20, 0.25, 2e-4            # f: 10 bins of the record
    theta = np.arange(R * S) / S
    x = amplitude * np.cos(2 * np.pi * h * theta + h * a * np.sin(2 * np.pi * f * theta))
    amps = _peak_amplitudes(x)
    sigma = a / math.sqrt(2.0)
    per_side = amplitude**2 * h**2 * sigma**2 / 2.0
    for order in (h - f, h + f):
        assert amps[int(round(order * R))] ** 2 == pytest.approx(per_side, rel=1e-3)
    assert float(phase_noise_spread(np.array([amplitude]), np.array([h]), sigma, 1.0)[0]) == \
        pytest.approx(2 * per_side, rel=1e-12)


def test_a_white_angle_error_spreads_its_power_evenly_over_the_window() -> None:
    """An angle error white within half an order (independent once-per-turn errors, as a
    tachometer's): the bins within the window hold ``A^2 h^2 sigma^2`` in all, and the
    per-bin figure of the formula is their mean."""
    rng = np.random.default_rng(3)
    amplitude, h, sigma = 1.0, 30, 1e-4
    n = R * S
    spec = np.zeros(n // 2 + 1, complex)
    band = np.arange(1, R // 2)                          # orders 1/R .. 0.5 - 1/R
    spec[band] = rng.normal(size=band.size) + 1j * rng.normal(size=band.size)
    eps = np.fft.irfft(spec, n)
    eps *= sigma / np.std(eps)
    theta = np.arange(n) / S
    amps = _peak_amplitudes(amplitude * np.cos(2 * np.pi * h * theta + h * eps))
    near = [h * R + d for d in range(-R // 2, R // 2 + 1) if d != 0]
    total = float(np.sum(amps[near] ** 2))
    assert total == pytest.approx(amplitude**2 * h**2 * sigma**2, rel=0.02)
    per_bin = phase_noise_spread(np.array([amplitude]), np.array([h]), sigma, float(R))[0]
    assert per_bin == pytest.approx(total / R, rel=0.05)


def test_drift_leakage_is_the_sidelobe_of_a_line_off_its_bin() -> None:
    """A line ``delta`` bins off a bin reads ``A |sin(pi delta)| / (pi d)`` a whole ``d`` bins
    away (Dirichlet kernel, ``d >> delta``); ``delta = h sqrt(3) sigma / pi``."""
    amplitude, h, sigma = 0.5, 50, 2e-3
    delta = h * math.sqrt(3.0) * sigma / math.pi
    theta = np.arange(R * S) / S
    amps = _peak_amplitudes(amplitude * np.cos(2 * np.pi * (h + delta / R) * theta))
    for d in (8, 15):
        expected = float(drift_leakage(np.array([amplitude]), np.array([h]), sigma,
                                       np.array([d]))[0])
        assert amps[h * R + d] ** 2 == pytest.approx(expected, rel=2 * delta / d + 0.02)


def test_only_stronger_lines_within_the_window_explain_a_line() -> None:
    """A weaker line, a line beyond the noise window and the line itself explain nothing; no
    angle error, no spreading."""
    orders = np.array([10.0, 10.2])
    amps = np.array([1e-3, 1.0])
    strong_o = np.array([10.0, 10.2, 11.0])
    strong_a = np.array([1e-3, 1.0, 5.0])
    sigma, w = 1e-3, 0.5
    e = spreading_power(orders, amps, strong_o, strong_a, sigma, R, w)
    d = 0.2 * R
    expected0 = float(phase_noise_spread(np.array([1.0]), np.array([10.2]), sigma, 2 * w * R)[0]
                      + drift_leakage(np.array([1.0]), np.array([10.2]), sigma, np.array([d]))[0])
    assert e[0] == pytest.approx(expected0, rel=1e-12)
    assert e[1] == 0.0                   # only weaker lines, or lines an order away, near it
    assert np.all(spreading_power(orders, amps, strong_o, strong_a, 0.0, R, w) == 0.0)


@pytest.mark.parametrize("snr_db", [5.0, 10.0, 14.0, 20.0])
def test_log10_noise_probability_is_the_log_of_the_probability(snr_db: float) -> None:
    assert log10_noise_probability(snr_db, 150) == pytest.approx(
        math.log10(noise_probability(snr_db, 150)), rel=1e-9)


def test_log10_noise_probability_does_not_saturate() -> None:
    """Where ``p`` saturates (a confidence of exactly 1, the same ``p`` for 30 and 40 dB) its
    log keeps ordering the lines: ``log10 n - z^2 / ln 10``."""
    assert 1.0 - noise_probability(30.0, 150) == 1.0
    assert noise_probability(30.0, 150) == noise_probability(40.0, 150)
    assert log10_noise_probability(30.0, 150) == pytest.approx(
        math.log10(150) - 1000.0 / math.log(10.0), rel=1e-12)
    assert log10_noise_probability(40.0, 150) < log10_noise_probability(30.0, 150)
    assert log10_noise_probability(math.inf, 150) == -math.inf


@pytest.mark.parametrize(("s", "k", "m"), [(15.0, 2, 80), (30.0, 4, 80), (40.0, 8, 150),
                                           (25.0, 4, 4)])
def test_top_sum_log_survival_is_the_log_of_the_tail(s: float, k: int, m: int) -> None:
    assert top_sum_log_survival(s, k, m) == pytest.approx(math.log(top_sum_survival(s, k, m)),
                                                          rel=1e-6)


def test_top_sum_log_survival_keeps_a_far_tail() -> None:
    """Beyond 1e-300 the tail underflows; its log goes on falling, about one unit per unit of
    the sum (the strongest exponential's tail ``exp(-s)``)."""
    assert top_sum_survival(2000.0, 4, 80) == 0.0
    a, b = top_sum_log_survival(2000.0, 4, 80), top_sum_log_survival(2100.0, 4, 80)
    assert math.isfinite(a) and b < a
    assert (a - b) / 100.0 == pytest.approx(1.0, rel=0.05)
