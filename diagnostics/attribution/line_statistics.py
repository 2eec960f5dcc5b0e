"""Null distribution of the summed power of the K strongest of M noise-only fitted lines.

Under white noise a fitted complex line amplitude, over its standard error, has
``z^2 = |c|^2 / var ~ Exp(1)`` (a chi-square with two degrees of freedom, halved). A fault's
family spreads its energy over several lines (planet-pass sidebands), so the sum of its few
strongest ``z^2`` detects a fault that no single line shows, the way an energy detector does.
Its false-alarm probability is that of the sum of the K largest of M independent Exp(1)
variables. By Renyi's representation of exponential order statistics (the j-th largest is
``sum_{l >= j} Y_l / l`` with ``Y_l`` independent Exp(1); David & Nagaraja, *Order Statistics*,
3rd ed., 2003, Sec. 2.5),

    S_K = sum_{l=1}^{K} Y_l + K sum_{l=K+1}^{M} Y_l / l,

a weighted sum of independent exponentials with weights 1 (K times) and ``K / l``. Its tail is
computed here with the Lugannani-Rice saddlepoint formula (Butler, *Saddlepoint Approximations
with Applications*, 2007, Sec. 1.2), accurate to a few percent of the probability far into the
tail where a simulation would need billions of draws. Written by hand: SciPy has no distribution
for weighted sums of exponentials.

Estimated noise (short records). ``var`` is not known: it is the residual power within
``noise_window_orders`` of the line over its ``d`` complex degrees of freedom (a cell-averaging
CFAR), only ``d = 8-20`` bins in a record of 20-40 revolutions. Then ``d var_hat / var ~
Gamma(d, 1)``, independent of the line's own bin, and the measured ratio
``x = |c|^2 / var_hat = (|c|^2 / var) / (var_hat / var)`` is an ``F(2, 2d)`` variable with the
closed-form tail

    P(x >= x0) = (1 + x0 / d)^(-d)

(the false-alarm probability of a cell-averaging CFAR with a square-law detector over ``d``
reference cells: Richards, *Fundamentals of Radar Signal Processing*, 2005, Ch. 7; ``x`` is
``(chi2_2 / 2) / (chi2_2d / 2d)``, Fisher's ``F`` with 2 and ``2d`` degrees of freedom). It tends to
``exp(-x0)`` as ``d -> inf``, but at 11 dB (``x0 = 12.6``) with ``d = 10`` it is ``2.9e-4``
against ``3.4e-6``: 85 times heavier. Every detection rule of the attribution was designed on the
``Exp(1)`` null, so each measured ratio is mapped to the ``Exp(1)`` variable of the same tail
probability (the probability integral transform),

    y = -ln P(x >= x0) = d ln(1 + x0 / d),

:func:`exp_equivalent_power`; ``y`` is ``Exp(1)`` under noise whatever ``d`` is, so the line
thresholds, the top-K sums and :func:`noise_probability` keep their designed false-alarm rates
on records of any length (the residual windows of neighbouring lines overlap, so the ``y`` of one
family are not quite independent: the energy detector treats them as independent, as before).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.stats import gamma, norm

from diagnostics.errors import InputError


def renyi_weights(k: int, m: int) -> np.ndarray:
    """Weights ``w_l`` of the exponentials whose sum is the top-``k``-of-``m`` sum.

    Parameters
    ----------
    k : int
        Number of strongest lines summed, ``1 <= k <= m``.
    m : int
        Number of lines tested.

    Returns
    -------
    ndarray, shape (m,)
        ``1`` for ``l <= k``, ``k / l`` beyond.
    """
    if not (isinstance(k, int | np.integer) and isinstance(m, int | np.integer) and 1 <= k <= m):
        raise InputError(f"top-k sum needs whole numbers 1 <= k <= m (given k={k!r}, m={m!r})")
    l_index = np.arange(1, m + 1, dtype=float)
    return np.where(l_index <= k, 1.0, k / l_index)


def top_sum_survival(s: float, k: int, m: int) -> float:
    """``P(S_K >= s)``: chance that noise alone gives the ``k`` strongest of ``m`` lines a summed
    power ``sum z^2`` of at least ``s``.

    Parameters
    ----------
    s : float
        Observed sum of the ``k`` largest ``z^2 = (amplitude / standard error)^2`` (power ratios,
        not dB).
    k, m : int
        Lines summed and lines tested.

    Returns
    -------
    float
        The tail probability, in [0, 1]. Exact (a gamma tail) when ``k == m``; otherwise the
        Lugannani-Rice approximation above the mean; at or below the mean 1 (a conservative
        p-value: a detector only needs the far tail).
    """
    w = renyi_weights(k, m)
    if k == m:
        return float(gamma.sf(s, k))
    mean = float(w.sum())
    if not s > mean:
        return 1.0
    return _lugannani_rice(s, w)


def _lugannani_rice(s: float, w: np.ndarray) -> float:
    """Saddlepoint tail of ``sum w_l Y_l``, ``Y_l ~ Exp(1)``, at ``s`` (above its mean)."""
    top = 1.0 / float(w.max())

    def cgf_slope(u: float) -> float:           # K'(u) - s
        return float(np.sum(w / (1.0 - w * u))) - s

    # K'(u) runs from ~0 (u -> -inf) to +inf (u -> 1/max w): one root, bracketed below.
    lo = -1.0
    while cgf_slope(lo) > 0:
        lo *= 2.0
    hi = top * (1.0 - 1e-15)
    u = brentq(cgf_slope, lo, hi, xtol=1e-14, rtol=1e-14, maxiter=200)
    cgf = float(-np.sum(np.log1p(-w * u)))
    curvature = float(np.sum((w / (1.0 - w * u)) ** 2))
    if abs(u) < 1e-8:
        return 0.5
    r = math.copysign(math.sqrt(max(2.0 * (u * s - cgf), 0.0)), u)
    v = u * math.sqrt(curvature)
    tail = norm.sf(r) + norm.pdf(r) * (1.0 / v - 1.0 / r)
    return float(min(max(tail, 0.0), 1.0))


def line_tail_probability(snr_db: float, noise_dof: float) -> float:
    """``P(x >= x0)`` for a noise-only line whose power over its *estimated* noise is ``x0``.

    Parameters
    ----------
    snr_db : float
        ``10 log10 x0`` (equal to the line's ``20 log10(amplitude / noise)``), dB.
    noise_dof : float
        Complex degrees of freedom ``d`` of the noise estimate (``inf``: the noise is known).

    Returns
    -------
    float
        ``(1 + x0/d)^(-d)`` (module docstring), ``exp(-x0)`` for ``d = inf``.
    """
    return math.exp(-exp_equivalent_power(snr_db, noise_dof))


def exp_equivalent_power(snr_db: float, noise_dof: float) -> float:
    """The ``Exp(1)`` power ratio with the same noise tail as ``x0`` over a ``d``-dof estimate.

    ``y = d ln(1 + x0 / d)`` (module docstring); ``y <= x0``, equal for ``d = inf``; ``-inf`` dB
    stays 0 and ``+inf`` stays ``inf``.
    """
    if not math.isfinite(snr_db):
        return math.inf if snr_db > 0 else 0.0
    x0 = 10.0 ** (snr_db / 10.0)
    if not (noise_dof > 0):
        raise InputError(f"a noise estimate needs a positive number of degrees of freedom "
                         f"(given {noise_dof!r})")
    if math.isinf(noise_dof):
        return x0
    return noise_dof * math.log1p(x0 / noise_dof)


def exp_equivalent_db(snr_db: float, noise_dof: float) -> float:
    """:func:`exp_equivalent_power` in dB (``10 log10 y``): the SNR a line would need against a
    known noise to be as improbable under noise as ``snr_db`` is against a ``d``-dof estimate."""
    y = exp_equivalent_power(snr_db, noise_dof)
    if y == 0.0:
        return -math.inf
    return 10.0 * math.log10(y)


def noise_probability(strongest_snr_db: float, n_candidates: int) -> float:
    """Chance that white noise gives one of ``n`` fitted lines an SNR of ``strongest_snr_db``.

    A fitted complex amplitude of pure noise has ``|c|^2 / var ~ Exp(1)``, so one line exceeds
    ``z = 10^(SNR/20)`` with probability ``exp(-z^2)``, and the strongest of ``n`` independent
    ones with ``1 - (1 - exp(-z^2))^n``. Against an estimated noise, give the line's
    :func:`exp_equivalent_db`.
    """
    if not math.isfinite(strongest_snr_db):
        return 1.0
    z2 = (10.0 ** (strongest_snr_db / 20.0)) ** 2
    per_line = math.exp(-min(z2, 700.0))
    return float(-math.expm1(n_candidates * math.log1p(-min(per_line, 1.0 - 1e-16))))


# --------------------------------------------------------------------------------------------
# Noise probabilities in log space (raw statistics for a calibration, never saturated)
# --------------------------------------------------------------------------------------------
def log10_noise_probability(strongest_snr_db: float, n_candidates: int) -> float:
    """``log10`` of :func:`noise_probability`, computed so that it does not underflow.

    ``p = 1 - (1 - q)^n`` with ``q = exp(-z^2)``; for ``q`` too small for a float ``p = n q``
    to first order, so ``log10 p = log10 n - z^2 / ln 10``: a 73 dB line gives about
    ``-8.7e6`` rather than a ``p`` of 0 (a confidence of exactly 1).

    Returns
    -------
    float
        At most 0; ``-inf`` for an infinitely clear line (a noise-free record).
    """
    if not math.isfinite(strongest_snr_db):
        return -math.inf if strongest_snr_db > 0 else 0.0
    n = max(int(n_candidates), 1)
    z2 = 10.0 ** (strongest_snr_db / 10.0)
    if z2 < 600.0:
        p = -math.expm1(n * math.log1p(-min(math.exp(-z2), 1.0 - 1e-16)))
        if p > 0.0:
            return min(0.0, math.log10(p))
    return min(0.0, math.log10(n) - z2 / math.log(10.0))


def top_sum_log_survival(s: float, k: int, m: int) -> float:
    """Natural log of :func:`top_sum_survival`, accurate where the tail underflows.

    The exact case ``k == m`` is ``gamma.logsf``; otherwise the Lugannani-Rice formula in log
    form: ``P = phi(r) (Q(r)/phi(r) + 1/v - 1/r)`` (``Q`` the normal tail, ``phi`` its density),
    with the Mills ratio ``Q/phi`` from ``norm.logsf - norm.logpdf``, so that ``r`` of 40 or more
    (a tail under 1e-300) keeps its value. 0 at or below the mean, as :func:`top_sum_survival`.
    """
    w = renyi_weights(k, m)
    if k == m:
        return float(gamma.logsf(s, k))
    if not s > float(w.sum()):
        return 0.0
    if not math.isfinite(s):
        return -math.inf
    r, v = _lugannani_rice_terms(s, w)
    if r is None:
        return math.log(0.5)
    mills = math.exp(float(norm.logsf(r) - norm.logpdf(r)))
    bracket = mills + 1.0 / v - 1.0 / r
    if bracket <= 0.0:
        return min(0.0, float(norm.logsf(r)))
    return min(0.0, float(norm.logpdf(r)) + math.log(bracket))


@dataclass(frozen=True)
class TopSum:
    """The energy detector's best figure over the K tried (:func:`best_top_sum`).

    ``k``: lines summed (0 when no K could be tried); ``total``: their summed power
    ``sum y``; ``p_noise``: the smallest tail over the K tried, times their number (Bonferroni);
    ``log10_p_noise``: its ``log10`` computed in log space (unsaturated, at most 0).
    """

    k: int
    total: float
    p_noise: float
    log10_p_noise: float


def best_top_sum(y: np.ndarray, ks: tuple[int, ...]) -> TopSum:
    """The energy detector on ``m`` powers ``y`` (each ``Exp(1)`` under noise): for each ``K`` of
    ``ks`` below ``m`` the sum of the ``K`` largest against its null among the ``m``
    (:func:`top_sum_survival`), the smallest tail times the number of ``K`` tried.

    Parameters
    ----------
    y : ndarray
        ``Exp(1)``-equivalent powers of the lines tested (power ratios, not dB; finite).
    ks : tuple of int
        The ``K`` to try (``energy_top_k``).
    """
    y = np.sort(np.asarray(y, dtype=float))[::-1]
    m = int(y.size)
    tried = [k for k in ks if k < m]
    if not tried:
        return TopSum(0, 0.0, 1.0, 0.0)
    tails = {k: top_sum_survival(float(y[:k].sum()), k, m) for k in tried}
    best = min(tried, key=lambda k: tails[k])
    log_tail = min(top_sum_log_survival(float(y[:k].sum()), k, m) for k in tried)
    return TopSum(best, float(y[:best].sum()), min(1.0, len(tried) * tails[best]),
                  min(0.0, math.log10(len(tried)) + log_tail / math.log(10.0)))


def _lugannani_rice_terms(s: float, w: np.ndarray) -> tuple[float | None, float]:
    """The saddlepoint's ``r`` and ``v`` of :func:`_lugannani_rice` (``r`` None at the mean)."""
    top = 1.0 / float(w.max())

    def cgf_slope(u: float) -> float:
        return float(np.sum(w / (1.0 - w * u))) - s

    lo = -1.0
    while cgf_slope(lo) > 0:
        lo *= 2.0
    u = brentq(cgf_slope, lo, top * (1.0 - 1e-15), xtol=1e-14, rtol=1e-14, maxiter=200)
    if abs(u) < 1e-8:
        return None, 0.0
    cgf = float(-np.sum(np.log1p(-w * u)))
    curvature = float(np.sum((w / (1.0 - w * u)) ** 2))
    r = math.copysign(math.sqrt(max(2.0 * (u * s - cgf), 0.0)), u)
    return r, u * math.sqrt(curvature)


# --------------------------------------------------------------------------------------------
# Spreading of a strong line: what it explains of a weaker line near it
# --------------------------------------------------------------------------------------------
def phase_noise_spread(amplitude: np.ndarray, order: np.ndarray, angle_error_rms_rad: float,
                       spread_bins: float) -> np.ndarray:
    """Power a line spreads into each bin near it by a residual angle error (peak amplitude^2).

    A line ``A cos(2 pi h theta + phi)`` read on an angle with a zero-mean error
    ``eps(theta)`` of RMS ``sigma`` (rad of the reference shaft) is
    ``A cos(psi + h eps) ~ A cos psi - A h eps sin psi`` (small angle): the error term has
    mean square ``A^2 h^2 sigma^2 / 2``, i.e. ``A^2 h^2 sigma^2`` in squared peak amplitudes,
    spread over the offsets ``eps``'s spectrum occupies. For a sinusoidal error
    ``eps = a sin(2 pi f theta)`` (``sigma = a / sqrt 2``) that is the two sidebands
    ``A J_1(h a) ~ A h a / 2`` at ``+/- f``: ``A^2 h^2 sigma^2 / 2`` per side. A tachometer's
    angle is interpolated between pulses whose timing errors are independent, so its error is
    white up to the pulses' Nyquist order (half an order for one pulse per turn) and the
    power is spread evenly over ``spread_bins`` bins (the noise window's ``2 w R``, the same
    band for ``w = 0.5``):

        P_b = A^2 h^2 sigma^2 / spread_bins   per bin.

    Parameters
    ----------
    amplitude : ndarray
        Peak amplitudes ``A`` of the strong lines (signal units).
    order : ndarray
        Their orders ``h`` (of the reference shaft).
    angle_error_rms_rad : float
        ``sigma``, rad of the reference shaft.
    spread_bins : float
        Bins the spread power covers (> 0).

    Returns
    -------
    ndarray
        Squared peak amplitude a line in one of those bins would read from the spreading.
    """
    a = np.asarray(amplitude, dtype=float)
    h = np.asarray(order, dtype=float)
    return a**2 * (h * angle_error_rms_rad) ** 2 / spread_bins


def drift_leakage(amplitude: np.ndarray, order: np.ndarray, angle_error_rms_rad: float,
                  offset_bins: np.ndarray) -> np.ndarray:
    """Power a strong line leaks into a bin ``d`` away when the angle error drifts it off its
    bin (peak amplitude^2).

    A linear part of the angle error, a ramp of total span ``g`` over the record, moves a line
    of order ``h`` by ``h g / (2 pi)`` bins; a ramp's RMS is ``g / sqrt 12``, so an error of RMS
    ``sigma`` moves it by at most ``delta = h sqrt(3) sigma / pi`` bins. The fit puts the line
    on its nominal order, leaving the sidelobes of a line ``delta`` off a bin (the Dirichlet
    kernel at whole offsets, ``|sin(pi delta) / (pi (d - delta))|``):

        P_a = A^2 sin^2(pi delta) / (pi^2 d^2)    (|d| >= 1; ``delta`` capped at half a bin).

    Parameters
    ----------
    amplitude, order : ndarray
        The strong lines' peak amplitudes and orders.
    angle_error_rms_rad : float
        ``sigma``, rad of the reference shaft.
    offset_bins : ndarray
        Distance ``d`` of the weaker line from each strong line, in bins (same shape).
    """
    a = np.asarray(amplitude, dtype=float)
    delta = np.minimum(np.abs(np.asarray(order, dtype=float)) * math.sqrt(3.0)
                       * angle_error_rms_rad / math.pi, 0.5)
    d = np.maximum(np.abs(np.asarray(offset_bins, dtype=float)), 1.0)
    return a**2 * np.sin(np.pi * delta) ** 2 / (np.pi**2 * d**2)
