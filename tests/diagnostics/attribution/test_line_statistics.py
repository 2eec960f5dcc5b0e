"""Null distribution of the summed power of the strongest fitted lines (line_statistics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics.attribution.line_statistics import (
    exp_equivalent_db,
    exp_equivalent_power,
    line_tail_probability,
    noise_probability,
    renyi_weights,
    top_sum_survival,
)
from diagnostics.errors import InputError


def test_strongest_line_tail_is_exact_extreme_value() -> None:
    """k = 1: the largest of m Exp(1) exceeds s with probability 1 - (1 - e^-s)^m exactly; the
    saddlepoint must reproduce it far in the tail (1e-7), where detection thresholds live."""
    for m, s in ((50, 20.0), (150, 18.0)):
        exact = -math.expm1(m * math.log1p(-math.exp(-s)))
        assert top_sum_survival(s, 1, m) == pytest.approx(exact, rel=0.05)


def test_sum_of_all_lines_is_a_gamma_tail() -> None:
    """k = m: the sum of m Exp(1) is Gamma(m); P(Gamma(4) >= 20) = e^-20 (1 + 20 + 200 + 8000/6)."""
    exact = math.exp(-20.0) * (1 + 20 + 200 + 8000 / 6)
    assert top_sum_survival(20.0, 4, 4) == pytest.approx(exact, rel=1e-9)


def test_top_four_tail_matches_simulation() -> None:
    """The sum of the 4 largest of 60 exponentials: the formula agrees with 200 000 draws at the
    1 % point (sampling error ~2 %)."""
    rng = np.random.default_rng(7)
    draws = -np.sort(-rng.exponential(size=(200_000, 60)), axis=1)[:, :4].sum(axis=1)
    s = float(np.quantile(draws, 0.99))
    assert top_sum_survival(s, 4, 60) == pytest.approx(0.01, rel=0.08)


def test_renyi_weights_sum_to_the_mean() -> None:
    """E[S_k] = k + k (H_m - H_k): the weights are 1 for l <= k and k/l beyond."""
    w = renyi_weights(3, 10)
    harmonic = sum(1.0 / i for i in range(4, 11))
    assert w.sum() == pytest.approx(3 + 3 * harmonic)
    np.testing.assert_array_equal(w[:3], 1.0)


def test_bad_counts_are_refused() -> None:
    """k must be a whole number between 1 and m: the message names both."""
    with pytest.raises(InputError, match="k=5, m=4"):
        renyi_weights(5, 4)


def test_noise_probability_is_exp_minus_z_squared_for_one_line() -> None:
    """|c|^2/var ~ Exp(1) under noise: one line passes z = 10^(SNR/20) with exp(-z^2)."""
    assert noise_probability(10.0, 1) == pytest.approx(math.exp(-10.0), rel=1e-9)
    assert noise_probability(13.0, 100) > noise_probability(13.0, 1)
    assert noise_probability(-math.inf, 10) == 1.0


def _estimated_noise_ratios(rng: np.random.Generator, dof: int, size: int) -> np.ndarray:
    """|c|^2 of a noise-only complex line over the noise power estimated from ``dof`` other
    complex noise bins (what the local-floor fit does): independent Exp(1) over Gamma(d)/d."""
    line = rng.exponential(size=size)
    floor = rng.exponential(size=(size, dof)).mean(axis=1)
    return line / floor


@pytest.mark.parametrize("dof", [8, 15])
def test_estimated_noise_tail_is_the_cfar_formula(dof: int) -> None:
    """With the noise estimated from d complex bins, P(x >= x0) = (1 + x0/d)^-d, far above
    exp(-x0): at 11 dB with d = 8 the simulated tail matches the formula to its
    sampling error (1e6 draws, ~500 beyond: +/- 4.5 %) and is more than 100 times exp(-12.6)."""
    rng = np.random.default_rng(5)
    x = _estimated_noise_ratios(rng, dof, 1_000_000)
    x0 = 10.0 ** 1.1
    simulated = float(np.mean(x >= x0))
    formula = line_tail_probability(11.0, dof)
    assert formula == pytest.approx((1 + x0 / dof) ** -dof, rel=1e-12)
    assert simulated == pytest.approx(formula, rel=0.15)
    if dof == 8:
        assert formula > 100 * math.exp(-x0)


def test_exp_equivalent_power_is_exponential_under_estimated_noise() -> None:
    """The probability integral transform y = d ln(1 + x/d) of an F(2, 2d) ratio is Exp(1):
    its mean is 1 and its 1e-3 point is ln(1000) = 6.91, as a known-noise line's would be."""
    rng = np.random.default_rng(9)
    x = _estimated_noise_ratios(rng, 10, 400_000)
    y = np.array([exp_equivalent_power(10.0 * math.log10(v), 10) for v in x[:200_000]])
    assert y.mean() == pytest.approx(1.0, rel=0.01)
    assert float(np.quantile(y, 0.999)) == pytest.approx(math.log(1000.0), rel=0.04)


def test_known_noise_keeps_its_snr() -> None:
    """d = inf is the known-noise case: the equivalent SNR is the measured one; a finite d
    lowers it (11 dB against 8 bins is as likely under noise as 8.9 dB against a known floor)."""
    assert exp_equivalent_db(11.0, math.inf) == pytest.approx(11.0)
    assert exp_equivalent_db(11.0, 8) == pytest.approx(10 * math.log10(8 * math.log1p(10**1.1 / 8)))
    assert exp_equivalent_db(11.0, 8) < 9.5
    assert exp_equivalent_db(-math.inf, 8) == -math.inf
