"""Lines of known order fitted to the DFT bins of a band: :func:`fit_lines` and its numerics.

Lines of known order need not sit on a bin: each contributes ``c_j K(o_j R - k)`` to bin ``k``
(the Dirichlet kernel :func:`dirichlet`), so a joint least-squares fit separates lines closer
than the resolution and takes the leakage of every line into account, which reading bins
cannot (written by hand: no library fits known-frequency lines in the frequency domain).

A line ``c exp(i 2 pi a n / m)`` (``a`` its position in bins, ``m`` samples) puts
``c K(a - k)`` in DFT bin ``k``, with the Dirichlet kernel

``K(d) = exp(i pi d (m-1)/m) sin(pi d) / sin(pi d / m)``

(:func:`dirichlet`). Writing ``a = n_a + f_a`` (``n_a`` the nearest whole
bin) and using ``sin(pi (a - k)) = (-1)^(n_a - k) sin(pi f_a)`` and
``exp(-i x) / sin(x) = cot(x) - i`` gives the factorisation

``K(a - k) = u_a (cot(pi (a - k) / m) - i)``,  ``u_a = exp(i pi f_a) sin(pi f_a)``,

so the design matrix of a band is ``D = (T - i J) diag(u)`` with ``T`` the *real* matrix of
cotangents and ``J`` all ones. Its Gram matrix follows from one real product,

``(D^H D)_ij = conj(u_i) u_j [(T^T T)_ij + N + i (t_j - t_i)]``,  ``t_j = sum_k T_kj``

(``N`` bins), and ``D^H y``, ``D c`` from real matrix-vector products. A line exactly on a bin
(``f_a = 0``) is the column ``m e_{n_a}``, handled apart. The normal equations are solved by a
Cholesky factorisation of the Gram matrix scaled to a unit diagonal; the diagonal of its inverse
gives the standard errors. Compared with ``numpy.linalg.lstsq`` (an SVD of the complex design)
and ``numpy.linalg.pinv`` of the Gram matrix this takes one real ``N x L`` product instead of
complex SVDs: about 25 ms instead of 300 ms for ``N = 8500`` bins and ``L = 170`` lines.

Normal equations square the condition number. The fast path is therefore used only when the
scaled Gram matrix is well conditioned (1-norm condition number at most
:data:`MAX_CONDITION`: the solution then agrees with ``lstsq`` to about ``1e-10`` relative); a
nearly singular fit, where ``lstsq`` and ``pinv`` truncate small singular values, is left to them
(:func:`reference_least_squares`, the original computation), so it is not changed either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from diagnostics.settings import DEFAULT_SETTINGS

#: Largest 1-norm condition number of the unit-diagonal Gram matrix solved by Cholesky.
MAX_CONDITION = 1e6
#: A line within this many bins of a bin outside the fitted bins has no column to speak of (its
#: column is rounding noise): it is fitted as the zero column, as ``lstsq`` and ``pinv`` do.
NULL_OFFSET_BINS = 1e-9


def dirichlet(delta: np.ndarray, m: int) -> np.ndarray:
    """DFT of ``exp(i 2 pi delta n / m)``, ``n = 0..m-1``, at bin 0: the Dirichlet kernel.

    ``K(delta) = sum_n exp(i 2 pi delta n / m) = exp(i pi delta (m-1)/m) sin(pi delta) /
    sin(pi delta / m)``, equal to ``m`` at ``delta = 0`` and zero at the other whole numbers.
    """
    delta = np.asarray(delta, dtype=float)
    out = np.empty(delta.shape, dtype=complex)
    small = np.abs(np.sin(np.pi * delta / m)) < 1e-12
    d = delta[~small]
    out[~small] = np.exp(1j * np.pi * d * (m - 1) / m) * np.sin(np.pi * d) / np.sin(np.pi * d / m)
    out[small] = m * np.exp(1j * np.pi * delta[small] * (m - 1) / m)
    return out


@dataclass(frozen=True)
class LineFit:
    """Least-squares complex amplitudes of lines at known orders in one band of a DFT.

    ``coefficients[j] = (A_j / 2) exp(i phi_j)`` for a line ``A_j cos(2 pi o_j theta + phi_j)``
    (signal units); ``std[j]`` its standard error from the residual near the line (the local
    floor, see :func:`fit_lines`); ``bin_noise`` the RMS residual per DFT bin of the whole band;
    ``inflation[j]`` how much the line's estimate suffers from its neighbours (1 = alone);
    ``noise_dof[j]`` the complex degrees of freedom of the noise estimate behind ``std[j]`` (the
    residual bins of its window less the lines fitted there, or the band's when the window has
    too few), which sets the null distribution of ``|c| / std``
    (:func:`diagnostics.attribution.line_statistics.line_tail_probability`).
    """

    orders: np.ndarray
    coefficients: np.ndarray
    std: np.ndarray
    bin_noise: float
    inflation: np.ndarray | None = None
    noise_dof: np.ndarray | None = None


def fit_lines(dft: np.ndarray, revolutions: int, n_samples: int, band: tuple[float, float],
              orders: np.ndarray, *,
              noise_window_orders: float = DEFAULT_SETTINGS.noise_window_orders,
              min_noise_dof: int = DEFAULT_SETTINGS.min_noise_dof) -> LineFit:
    """Fit lines of known orders to the DFT bins of a band, grid bins excluded.

    The bins of whole orders hold the healthy lines exactly (a whole number of revolutions) and
    are left out.

    Each line's standard error uses the residual *near it* (:func:`local_bin_variance`, within
    ``noise_window_orders``), not the band's: the floor of an order spectrum is not white. Every
    strong grid line carries a skirt of phase noise (the angle error of a once-per-revolution
    tachometer, sampled, is a random phase modulation of every line in proportion to its order,
    here typically 40-60 dB under the mesh line within an order of it), so the floor next to
    the mesh line is 10-30 dB above the floor between planet-pass lines. Against the band's
    average a skirt bin reads as a line; against its neighbours it does not (the cell-averaging
    CFAR detector of radar).

    Parameters
    ----------
    dft : ndarray of complex
        ``rfft`` of a record of ``revolutions`` whole revolutions.
    revolutions : int
        ``R``: bin ``k`` is order ``k / R``.
    n_samples : int
        Samples of the transformed record.
    band : (float, float)
        Orders fitted.
    orders : ndarray
        Orders of the lines, increasing.
    noise_window_orders, min_noise_dof
        The local floor's window and its fewest degrees of freedom
        (:class:`diagnostics.settings.DiagnosisSettings`).
    """
    r = revolutions
    k = np.arange(max(1, math.ceil(band[0] * r)), min(dft.size - 1, math.floor(band[1] * r)) + 1)
    k = k[k % r != 0]
    if orders.size == 0 or k.size <= orders.size:
        return LineFit(orders, np.zeros(orders.size, complex), np.full(orders.size, np.inf), 0.0)
    coef, resid, gram_diag, inverse_diag = dirichlet_least_squares(dft[k], k, orders * r,
                                                                   n_samples)
    dof = max(k.size - orders.size, 1)
    bin_var = float(np.vdot(resid, resid).real) / dof
    diag = np.maximum(inverse_diag, 0.0)
    std = np.sqrt(diag * local_bin_variance(resid, k / r, orders, noise_window_orders,
                                            min_dof=min_noise_dof))
    # Variance inflation: how much a line's estimate suffers from its neighbours (1 = alone).
    inflation = np.maximum(diag * gram_diag, 1.0)
    noise_dof = local_noise_dof(k / r, orders, noise_window_orders, min_dof=min_noise_dof)
    return LineFit(orders, coef, std, math.sqrt(bin_var), inflation, noise_dof)


def local_bin_variance(resid: np.ndarray, bin_orders: np.ndarray, orders: np.ndarray,
                       half_width: float, fitted: np.ndarray | None = None, *,
                       min_dof: int = DEFAULT_SETTINGS.min_noise_dof) -> np.ndarray:
    """Residual power per bin within ``half_width`` orders of each order, per degree of freedom.

    The degrees of freedom are the window's bins (grid bins are not among them) minus the lines
    fitted in it (``fitted``, sorted; default ``orders``); a window left with fewer than
    ``min_dof`` takes the band's variance.
    """
    fitted = orders if fitted is None else fitted
    power = np.abs(resid) ** 2
    cum = np.r_[0.0, np.cumsum(power)]
    lo = np.searchsorted(bin_orders, orders - half_width, side="left")
    hi = np.searchsorted(bin_orders, orders + half_width, side="right")
    n_lines = (np.searchsorted(fitted, orders + half_width, side="right")
               - np.searchsorted(fitted, orders - half_width, side="left"))
    dof = (hi - lo) - n_lines
    band_var = float(cum[-1]) / max(resid.size - fitted.size, 1)
    local = (cum[hi] - cum[lo]) / np.maximum(dof, 1)
    return np.where(dof >= min_dof, local, band_var)


def local_noise_dof(bin_orders: np.ndarray, orders: np.ndarray, half_width: float,
                    fitted: np.ndarray | None = None, *,
                    min_dof: int = DEFAULT_SETTINGS.min_noise_dof) -> np.ndarray:
    """Complex degrees of freedom of each line's noise estimate in :func:`local_bin_variance`.

    The window's bins less the lines fitted in it, or the band's bins less all its lines when
    the window has fewer than ``min_dof`` (the fallback :func:`local_bin_variance` takes).
    """
    fitted = orders if fitted is None else fitted
    lo = np.searchsorted(bin_orders, orders - half_width, side="left")
    hi = np.searchsorted(bin_orders, orders + half_width, side="right")
    n_lines = (np.searchsorted(fitted, orders + half_width, side="right")
               - np.searchsorted(fitted, orders - half_width, side="left"))
    dof = (hi - lo) - n_lines
    band_dof = max(bin_orders.size - fitted.size, 1)
    return np.where(dof >= min_dof, dof, band_dof).astype(float)


def dirichlet_least_squares(y: np.ndarray, bins: np.ndarray, positions: np.ndarray,
                            n_samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    """Complex amplitudes of lines at known positions from some bins of a DFT.

    Parameters
    ----------
    y : ndarray of complex
        The DFT values at ``bins``.
    bins : ndarray of int
        The fitted DFT bins, increasing.
    positions : ndarray of float
        Line positions in bins (order times revolutions), distinct.
    n_samples : int
        Samples of the transformed record (the ``m`` of the Dirichlet kernel).

    Returns
    -------
    coefficients : ndarray of complex
        The least-squares amplitudes ``c`` of ``y ~ D c``.
    residual : ndarray of complex
        ``y - D c``.
    gram_diagonal : ndarray of float
        ``diag(D^H D)``.
    inverse_diagonal : ndarray of float
        ``diag((D^H D)^-1)`` (of the pseudo-inverse on the reference path).
    """
    fast = _normal_equations(np.asarray(y, dtype=complex), np.asarray(bins),
                             np.asarray(positions, dtype=float), int(n_samples))
    if fast is not None:
        return fast
    return reference_least_squares(y, bins, positions, n_samples)


def reference_least_squares(y: np.ndarray, bins: np.ndarray, positions: np.ndarray,
                            n_samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                     np.ndarray]:
    """:func:`dirichlet_least_squares` by ``lstsq`` and ``pinv`` of the full complex design."""
    design = dirichlet(positions[None, :] - bins[:, None], n_samples)
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    resid = y - design @ coef
    gram = design.conj().T @ design
    inverse = np.linalg.pinv(gram)
    return coef, resid, np.real(np.diag(gram)), np.real(np.diag(inverse))


def _normal_equations(y: np.ndarray, k: np.ndarray, a: np.ndarray,
                      m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """The fast path (module docstring); ``None`` when the fit is too ill-conditioned for it."""
    n_bins, n_lines = k.size, a.size
    whole = np.round(a)
    frac = a - whole                                   # exact
    row = np.searchsorted(k, whole)
    row = np.minimum(row, n_bins - 1)
    present = k[row] == whole
    on_bin = (frac == 0.0) & present                   # column m e_row
    null = (np.abs(frac) < NULL_OFFSET_BINS) & ~present
    dense = ~(on_bin | null)
    # a - k exactly as the reference forms it: (whole - k) + frac is the same single rounding.
    delta = (whole[None, :] - k[:, None]).astype(float) + frac[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = 1.0 / np.tan(np.pi * delta / m)
    t[:, ~dense] = 0.0
    u = np.where(dense, np.exp(1j * np.pi * frac) * np.sin(np.pi * frac), 0.0)
    if not np.all(np.isfinite(t)):
        return None
    tsum = t.sum(axis=0)
    gram = np.conj(u)[:, None] * u[None, :] * (t.T @ t + n_bins
                                               + 1j * (tsum[None, :] - tsum[:, None]))
    yy = np.column_stack([y.real, y.imag])
    ty = t.T @ yy
    rhs = np.conj(u) * (ty[:, 0] + 1j * ty[:, 1] + 1j * y.sum())
    # Lines exactly on a bin: column m e_row, so D^H D gains m D0[row, :] and m^2 on the diagonal.
    ones = np.flatnonzero(on_bin)
    if ones.size:
        rows = row[ones]
        d0 = u[None, :] * (t[rows, :] - 1j)            # dense columns' values at those bins
        gram[:, ones] += m * np.conj(d0).T
        gram[ones, :] += m * d0
        gram[ones, ones] += float(m) ** 2
        rhs[ones] += m * y[rows]
    live = np.flatnonzero(~null)
    g = gram[np.ix_(live, live)]
    diag = np.real(np.diag(g)).copy()
    if live.size == 0 or np.any(diag <= 0.0) or not np.all(np.isfinite(g)):
        return None
    scale = 1.0 / np.sqrt(diag)
    g_scaled = scale[:, None] * g * scale[None, :]
    try:
        factor = scipy.linalg.cho_factor(g_scaled, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return None
    inverse = scipy.linalg.cho_solve(factor, np.eye(live.size), check_finite=False)
    norm1 = np.abs(g_scaled).sum(axis=0).max()
    if not math.isfinite(norm1) or norm1 * np.abs(inverse).sum(axis=0).max() > MAX_CONDITION:
        return None
    coef = np.zeros(n_lines, dtype=complex)
    coef[live] = scale * (inverse @ (scale * rhs[live]))
    inverse_diag = np.zeros(n_lines)
    inverse_diag[live] = np.real(np.diag(inverse)) * scale**2
    gram_diag = np.zeros(n_lines)
    gram_diag[live] = diag
    # Residual y - D c, with D c = T (u c) - i sum(u c) (+ the on-bin columns).
    w = u * coef
    tw = t @ np.column_stack([w.real, w.imag])
    fitted = tw[:, 0] + 1j * tw[:, 1] - 1j * w.sum()
    if ones.size:
        np.add.at(fitted, row[ones], m * coef[ones])
    return coef, y - fitted, gram_diag, inverse_diag
