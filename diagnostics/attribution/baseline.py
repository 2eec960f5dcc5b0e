"""The held member against a baseline record: changes of the healthy grid lines' shape.

A run-out of the held member (the ring with the ring fixed: ``H_r/c = 1``) modulates its meshes
at whole carrier orders, so it moves no line to a new order: it can only show as a change of the
grid lines ``H_m + k`` against a healthy record of the same gearbox at the same operating point.
Without such a record the report says the member cannot be judged.

Two healthy records of one gearbox are never quite alike: another load, a remounted sensor or
another gain of the acquisition scales every line alike, and a speed a few per cent off moves the
lines across the housing's transfer function, a gain that changes slowly over the band. A held
member's run-out changes the *shape* of each planet's pass instead: the lines relative to each
other. So the common gain and slope are fitted and taken out first (:func:`fit_common_gain`), and
only what remains is judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import erfcx

from diagnostics.attribution.families import FamilyAnalysis, mesh_present
from diagnostics.attribution.line_statistics import (
    best_top_sum,
    log10_noise_probability,
    noise_probability,
)
from diagnostics.report import Attribution, BaselineComparison, Evidence
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings


@dataclass(frozen=True)
class GainFit:
    """The record's grid lines as the baseline's times a gain and slope per band, and the rest.

    The model of line ``k`` (band ``j``: mesh harmonic ``l_j``; shift ``k`` from ``l_j H_m``,
    offset ``u_k = k / (l_j H_m)``) is ``a_k = g_j e^{i k delta} (1 + s_j u_k) b_k + e_k``
    (:func:`fit_common_gain`). ``gain`` and ``slope`` are the first band's ``g`` (complex with
    phases, real without) and ``s`` (real: the slope of the transfer path's magnitude),
    ``gains`` and ``slopes`` every band's, ``offset_rad`` the fitted carrier-angle offset
    ``delta`` (None when it is not fitted), ``residual`` ``a_k`` less the model, ``z`` each
    residual over its own noise (``z_k^2 ~ Exp(1)`` under noise alone, less the part the fit
    absorbed), ``fitted`` the model.
    """

    gain: complex
    slope: float
    residual: np.ndarray
    z: np.ndarray
    fitted: np.ndarray
    gains: tuple[complex, ...] = ()
    slopes: tuple[float, ...] = ()
    offset_rad: float | None = None


@dataclass(frozen=True)
class _Layout:
    """Where each band's parameters sit in the real parameter vector ``p``: per band
    ``(Re g, [Im g,] s)``, then ``delta`` when the carrier-angle offset is fitted."""

    band: np.ndarray
    n_bands: int
    complex_gain: bool
    fit_offset: bool

    @property
    def per_band(self) -> int:
        return 3 if self.complex_gain else 2

    @property
    def size(self) -> int:
        return self.n_bands * self.per_band + int(self.fit_offset)

    def gains(self, p: np.ndarray) -> np.ndarray:
        q = p[:self.n_bands * self.per_band].reshape(self.n_bands, self.per_band)
        return q[:, 0] + 1j * q[:, 1] if self.complex_gain else q[:, 0].astype(complex)

    def slope_index(self) -> np.ndarray:
        return np.arange(self.n_bands) * self.per_band + self.per_band - 1

    def start(self, delta: float) -> np.ndarray:
        p = np.zeros(self.size)
        p[np.arange(self.n_bands) * self.per_band] = 1.0
        if self.fit_offset:
            p[-1] = delta
        return p


def _model(p: np.ndarray, b: np.ndarray, u: np.ndarray, shift: np.ndarray, lay: _Layout
           ) -> tuple[np.ndarray, np.ndarray]:
    """``g_j e^{i k delta} (1 + s_j u) b`` and its derivatives by the real parameters ``p``."""
    g = lay.gains(p)[lay.band]
    s = p[lay.slope_index()][lay.band]
    turn = np.exp(1j * shift * p[-1]) if lay.fit_offset else np.ones(b.size)
    shape = turn * (1.0 + s * u) * b
    fitted = g * shape
    jac = np.zeros((b.size, lay.size), dtype=complex)
    rows = np.arange(b.size)
    first = lay.band * lay.per_band
    jac[rows, first] = shape
    if lay.complex_gain:
        jac[rows, first + 1] = 1j * shape
    jac[rows, first + lay.per_band - 1] = g * turn * u * b
    if lay.fit_offset:
        jac[:, -1] = 1j * shift * fitted
    return fitted, jac


def _line_variance(p: np.ndarray, u: np.ndarray, noise_a: np.ndarray, noise_b: np.ndarray,
                   lay: _Layout) -> np.ndarray:
    """``Sigma_k = sigma_a^2 + |g_j (1 + s_j u_k)|^2 sigma_b^2``: the noise of a line's residual."""
    g = lay.gains(p)[lay.band]
    s = p[lay.slope_index()][lay.band]
    return np.maximum(noise_a ** 2 + np.abs(g * (1.0 + s * u)) ** 2 * noise_b ** 2, 1e-300)


def _real(z: np.ndarray, complex_gain: bool) -> np.ndarray:
    """Complex rows as their real and imaginary parts (magnitudes: the real part only)."""
    return np.concatenate([z.real, z.imag]) if complex_gain else np.real(z)


def _offset_start(a: np.ndarray, b: np.ndarray, shift: np.ndarray, lay: _Layout,
                  weight: np.ndarray, steps: int) -> float:
    """The carrier-angle offset where the bands' gains alone fit best: the maximum over a grid
    of ``delta`` of ``sum_j |sum_k w_k a_k conj(b_k) e^{-i k delta}|^2 / sum_k w_k |b_k|^2``
    (Gauss-Newton then starts there: the offset is any angle, and ``k delta`` wraps)."""
    grid = np.linspace(-math.pi, math.pi, steps, endpoint=False)
    turn = np.exp(-1j * np.outer(grid, shift))
    score = np.zeros(grid.size)
    for j in range(lay.n_bands):
        on = lay.band == j
        cross = turn[:, on] @ (weight[on] * a[on] * np.conj(b[on]))
        score += np.abs(cross) ** 2 / max(float(np.sum(weight[on] * np.abs(b[on]) ** 2)), 1e-300)
    return float(grid[int(np.argmax(score))])


def fit_common_gain(a: np.ndarray, b: np.ndarray, offsets: np.ndarray, noise_a: float | np.ndarray,
                    noise_b: float | np.ndarray, iterations: int = 6, *,
                    band: np.ndarray | None = None, slope_scale: float = math.inf,
                    shifts: np.ndarray | None = None) -> GainFit:
    """Fit a gain ``g_j`` and slope ``s_j`` per band of the lines ``a`` on ``b``, and judge the rest.

    The model is ``a_k = g_j e^{i k delta} (1 + s_j u_k) b_k + e_k``, ``u_k = k / (l_j H_m)``
    (line ``k`` of band ``j``, the grid lines ``l_j H_m + k`` of mesh harmonic ``l_j``): ``g_j``
    a gain of the band (another load, a remounted sensor; complex for complex amplitudes, where
    its phase is a constant offset between the records' angles; one per band since a load
    changes the mesh harmonics' ratio), ``s_j`` a real slope over the band (a speed a few per
    cent off moves the lines across the magnitude of the housing's transfer function). The
    slope is real on purpose: a phase slope across the lines is what a held member's run-out
    makes (the odd part of its modulation across each planet's pass), and is left to be judged.
    With ``shifts`` (complex amplitudes whose carrier angles are known only up to an offset: an
    input-shaft tachometer, or none) the offset ``delta`` is fitted too: a carrier-angle shift
    between two records turns line ``l H_m + k`` by ``k delta`` once ``g_j`` has taken the
    band's common phase.

    The slope has a Gaussian prior ``s_j ~ N(0, slope_scale^2)`` (a ridge; ``inf``: unbounded):
    it stands only for a small difference of speed or load, and bounded so it cannot absorb a
    held member's change of shape (``baseline_slope_per_speed``).

    The noise of ``e_k`` is that of ``a_k`` and that of ``b_k`` carried through the gain:
    ``Sigma_k = sigma_a^2 + |g_j (1 + s_j u_k)|^2 sigma_b^2`` (errors in the regressor, to first
    order: the lines that carry the fit stand far above the noise). The real parameters ``p``
    minimise ``sum |e_k|^2 / Sigma_k + sum_j s_j^2 / (2 slope_scale^2)`` (Gauss-Newton, the
    weights updated each step; the prior as one more row). With ``J`` the model's derivatives
    in real rows scaled by ``1 / sqrt(Sigma)`` (each real part of the scaled noise has variance
    1/2) and the prior's rows, ``C = (J^T J)^-1 / 2`` is the parameters' posterior covariance,
    and line ``k``'s residual (two real parts) has the covariance
    ``V_k = (Sigma_k / 2) I - G_k C G_k^T`` (``G_k`` its unscaled rows of the derivatives; the
    same form with the prior when the true slope is drawn from it). Its statistic
    ``z_k^2 = r_k^T V_k^-1 r_k / 2`` is then ``Exp(1)`` (half a chi-square of 2 dof) under
    complex Gaussian noise, whatever share of the line the fit took: the designed false-alarm
    rate ``exp(-z^2)`` of one line holds for the residual too. For magnitudes (one real part,
    ``r_k^2 / V_k`` chi-square of 1 dof) ``P(z_k > z) = erfc(z)``, under ``exp(-z^2)``.

    Parameters
    ----------
    a, b : ndarray
        The record's and the baseline's line amplitudes (complex, or real magnitudes).
    offsets : ndarray
        ``u_k`` of each line.
    noise_a, noise_b : float or ndarray
        The complex noise standard deviation of one line of each record (``sqrt(E|e|^2)``,
        signal units), or of each line.
    iterations : int
        Gauss-Newton steps.
    band : ndarray of int, optional
        Each line's band ``0 .. n-1`` (None: one band).
    slope_scale : float
        The prior's standard deviation of each slope (``inf``: no prior).
    shifts : ndarray, optional
        ``k`` of each line: fit the carrier-angle offset (complex amplitudes only).
    """
    a, b, u = np.asarray(a), np.asarray(b), np.asarray(offsets, dtype=float)
    complex_gain = np.iscomplexobj(a) or np.iscomplexobj(b)
    band = np.zeros(a.size, dtype=int) if band is None else np.asarray(band, dtype=int)
    fit_offset = shifts is not None and complex_gain
    shift = np.zeros(a.size) if shifts is None else np.asarray(shifts, dtype=float)
    lay = _Layout(band, int(band.max()) + 1 if band.size else 1, complex_gain, fit_offset)
    noise_a = np.broadcast_to(np.asarray(noise_a, dtype=float), a.shape)
    noise_b = np.broadcast_to(np.asarray(noise_b, dtype=float), a.shape)
    prior = np.zeros(lay.size)
    if math.isfinite(slope_scale):
        prior[lay.slope_index()] = 1.0 / (math.sqrt(2.0) * max(slope_scale, 1e-12))
    delta0 = 0.0
    if fit_offset:
        weight = 1.0 / np.maximum(noise_a ** 2 + noise_b ** 2, 1e-300)
        delta0 = _offset_start(a, b, shift, lay, weight, steps=64 * int(np.max(np.abs(shift)) + 1))
    p = lay.start(delta0)
    for _ in range(max(iterations, 1)):
        fitted, jac = _model(p, b, u, shift, lay)
        sigma2 = _line_variance(p, u, noise_a, noise_b, lay)
        scale = 1.0 / np.sqrt(sigma2)
        rows = np.vstack([_real(scale[:, None] * jac, complex_gain), np.diag(prior)])
        target = np.concatenate([_real(scale * (a - fitted), complex_gain), -prior * p])
        p = p + np.linalg.lstsq(rows, target, rcond=None)[0]
    fitted, jac = _model(p, b, u, shift, lay)
    sigma2 = _line_variance(p, u, noise_a, noise_b, lay)
    j = _real(jac / np.sqrt(sigma2)[:, None], complex_gain)
    cov = np.linalg.pinv(j.T @ j + np.diag(prior ** 2)) / 2.0
    residual = a - fitted
    gains = lay.gains(p)
    slopes = p[lay.slope_index()]
    offset = float(np.angle(np.exp(1j * p[-1]))) if fit_offset else None
    return GainFit(complex(gains[0]), float(slopes[0]), residual,
                   _line_z(residual, jac, cov, sigma2, complex_gain), fitted,
                   tuple(complex(g) for g in gains), tuple(float(s) for s in slopes), offset)


def _line_z(residual: np.ndarray, jac: np.ndarray, cov: np.ndarray, sigma2: np.ndarray,
            complex_gain: bool) -> np.ndarray:
    """``z_k = sqrt(r_k^T V_k^-1 r_k / 2)`` with ``V_k = (Sigma_k / 2) I - G_k C G_k^T``."""
    z = np.empty(residual.size)
    for k in range(residual.size):
        rows = np.vstack([jac[k].real, jac[k].imag]) if complex_gain else jac[k].real[None, :]
        r = np.array([residual[k].real, residual[k].imag]) if complex_gain \
            else np.array([residual[k].real])
        v = 0.5 * sigma2[k] * np.eye(r.size) - rows @ cov @ rows.T
        # A line the fit takes whole (a single strong line) keeps no dof of its own: guard.
        v += 1e-12 * sigma2[k] * np.eye(r.size)
        z[k] = math.sqrt(max(float(r @ np.linalg.solve(v, r)) / 2.0, 0.0))
    return z


@dataclass(frozen=True)
class BaselineChange:
    """Grid lines that changed against the baseline record once the common gain is out.

    ``lines``: the evidence (the energy detector's summed change first when it detected, then the
    strongest changed or summed lines); ``relative_change``: the RMS residual of all the lines
    compared over the RMS of the fitted lines; ``lines_compared``: how many were compared (the
    number of chances noise had); ``changed``: a run-out is reported (``rule`` says by which
    test: ``"changed lines"`` or ``"summed change"``); ``fit``: the gain and slope taken out;
    ``changed_lines``: how many lines changed on their own; ``p_noise`` and ``log10_p_noise``:
    the chance that noise gives the detecting statistics (the smaller of the strongest changed
    line's among the lines compared and the summed change's; the log computed in log space,
    unsaturated).
    """

    lines: tuple[Evidence, ...]
    relative_change: float
    changed: bool
    lines_compared: int = 0
    fit: GainFit | None = None
    changed_lines: int = 0
    rule: str | None = None
    p_noise: float = 1.0
    log10_p_noise: float = 0.0
    harmonics: tuple[int, ...] = (1,)


def grid_lines(analysis: FamilyAnalysis, settings: DiagnosisSettings = DEFAULT_SETTINGS,
               harmonic: int = 1) -> tuple[np.ndarray, np.ndarray, float]:
    """The grid lines ``l H_m + k``, ``|k| <=`` :meth:`~diagnostics.settings.DiagnosisSettings.
    max_shift`, of a record's mesh harmonic ``l``: their orders, complex peak amplitudes
    ``2 X / M`` (signal units) and the complex noise standard deviation of one line
    (``2 sigma_bin / M``: the band's line fit's, or for a band the families did not fit the
    bins between the grid lines', :func:`between_grid_noise`)."""
    fit, centre = analysis.fit, harmonic * analysis.orders.mesh
    span = settings.max_shift(analysis.orders.n_planets)
    m, r = fit.transform_length, fit.revolutions
    orders = np.arange(math.ceil(centre - span), math.floor(centre + span) + 1)
    noise = fit.harmonics[harmonic].bin_noise if harmonic in fit.harmonics else \
        between_grid_noise(fit.dft, r, centre, span + settings.band_margin_orders)
    return orders, 2.0 * fit.dft[orders * r] / m, 2.0 * noise / m


def between_grid_noise(dft: np.ndarray, revolutions: int, centre: float, span: float) -> float:
    """The RMS noise of one DFT bin from the bins between the whole orders within ``span`` of
    ``centre``: ``median |X|^2 / ln 2`` (``|X|^2`` of complex Gaussian noise is exponential,
    its median ``ln 2`` of its mean; the median ignores the few lines of moving members)."""
    r = revolutions
    lo, hi = max(int((centre - span) * r), 1), min(int((centre + span) * r), dft.size)
    k = np.arange(lo, hi)
    off = k[k % r != 0]
    if off.size == 0:
        return 0.0
    return math.sqrt(float(np.median(np.abs(dft[off]) ** 2)) / math.log(2.0))


def compared_harmonics(record: FamilyAnalysis, baseline: FamilyAnalysis,
                       settings: DiagnosisSettings = DEFAULT_SETTINGS) -> list[int]:
    """The mesh harmonics whose grid lines both records show: the first always, each other up to
    ``max_mesh_harmonics`` when its band lies below both records' highest order and its grid
    lines stand out in both (:func:`~diagnostics.attribution.families.mesh_present`: a held
    member's run-out modulates every harmonic of its mesh)."""
    orders = record.orders
    shift = settings.max_shift(orders.n_planets)
    span = shift + settings.band_margin_orders
    reach = orders.n_planets if orders.rotating_carrier else 0
    found = [1]
    for ell in range(2, settings.max_mesh_harmonics + 1):
        centre = ell * orders.mesh
        if all(centre + span + settings.harmonic_headroom_orders
               < 0.5 * f.transform_length / f.revolutions
               and mesh_present(f.dft, f.revolutions, centre, span, reach, settings)
               for f in (record.fit, baseline.fit)):
            found.append(ell)
    return found


@dataclass(frozen=True)
class GridBands:
    """The grid lines of the compared harmonics of two records, line by line: ``orders``,
    ``shifts`` ``k`` from the band's ``l H_m``, ``offsets`` ``u_k = k / (l H_m)``, ``band``
    (index into ``harmonics``), amplitudes ``a`` and ``b``, the noise of each line in each
    record and the floor of a change (``baseline_min_change`` of the band's mesh line)."""

    harmonics: tuple[int, ...]
    orders: np.ndarray
    shifts: np.ndarray
    offsets: np.ndarray
    band: np.ndarray
    a: np.ndarray
    b: np.ndarray
    noise_a: np.ndarray
    noise_b: np.ndarray
    floor: np.ndarray


def grid_bands(record: FamilyAnalysis, baseline: FamilyAnalysis,
               settings: DiagnosisSettings = DEFAULT_SETTINGS) -> GridBands:
    """The :class:`GridBands` of :func:`compared_harmonics`."""
    harmonics = compared_harmonics(record, baseline, settings)
    parts: list[tuple[np.ndarray, ...]] = []
    m, r = record.fit.transform_length, record.fit.revolutions
    for j, ell in enumerate(harmonics):
        centre = ell * record.orders.mesh
        orders, a, na = grid_lines(record, settings, ell)
        _, b, nb = grid_lines(baseline, settings, ell)
        mesh_line = record.fit.mesh_amplitude if ell == 1 else \
            2.0 * abs(record.fit.dft[int(round(centre * r))]) / m
        ones = np.ones(orders.size)
        parts.append((orders, orders - centre, (orders - centre) / centre, j * ones, a, b,
                      na * ones, nb * ones, settings.baseline_min_change * mesh_line * ones))
    cols = [np.concatenate(c) for c in zip(*parts, strict=True)]
    return GridBands(tuple(harmonics), cols[0], cols[1], cols[2], cols[3].astype(int), *cols[4:])


def exp_equivalent(z: np.ndarray, complex_gain: bool) -> np.ndarray:
    """Each line's statistic as the ``Exp(1)`` power of the same noise tail: ``z^2`` for complex
    amplitudes (``z^2 ~ Exp(1)``), ``-ln erfc(z) = z^2 - ln erfcx(z)`` for magnitudes
    (``P(z_k > z) = erfc(z)``; the probability integral transform, written with the scaled
    ``erfcx`` so that a clear line keeps its value)."""
    z = np.asarray(z, dtype=float)
    return z ** 2 if complex_gain else z ** 2 - np.log(erfcx(z))


def slope_scale(speed_difference: float, settings: DiagnosisSettings = DEFAULT_SETTINGS) -> float:
    """The prior's scale of the band's slope: ``baseline_slope_per_speed |r| +
    baseline_slope_floor`` for records a fraction ``r`` apart in speed."""
    return settings.baseline_slope_per_speed * abs(speed_difference) + settings.baseline_slope_floor


def baseline_change(record: FamilyAnalysis, baseline: FamilyAnalysis, member_label: str,
                    use_phase: bool = True,
                    settings: DiagnosisSettings = DEFAULT_SETTINGS, *,
                    common_angle: bool = False,
                    speed_ratio: float | None = None) -> BaselineChange:
    """Compare the shape of the healthy-grid lines ``H_m + k`` of a record with its baseline's.

    The lines within the planet-pass spread (:func:`grid_lines`) are fitted as the baseline's
    times a common gain and slope (:func:`fit_common_gain`); what the fit leaves of a line is
    judged only when it is at least ``baseline_min_change`` of the mesh line (a guard against
    the differences of two healthy records the fit cannot take out). Two tests, either of which
    reports a run-out:

    - changed lines: ``baseline_min_lines`` lines at ``baseline_min_z`` times their own noise;
    - summed change (an energy detector, as the families'): the ``K`` strongest residual powers
      ``y_k`` (:func:`exp_equivalent`, ``Exp(1)`` under noise; 0 under the floor), ``K`` in
      ``energy_top_k``, summed and judged against the null of the top-``K`` sum of as many
      independent ``Exp(1)`` as lines compared
      (:func:`~diagnostics.attribution.line_statistics.best_top_sum`, Bonferroni over the
      ``K``), at ``energy_false_alarm``. A change spread over several lines, none of which
      stands out alone, is found so.

    The fitted parameters take three real degrees of freedom of the ``2 M`` (magnitudes: two of
    ``M``): each ``z_k`` is studentised with its own residual covariance (the parameters'
    uncertainty carried to the line), so each ``y_k`` is exactly ``Exp(1)`` at the margin, and
    the null treats the ``M`` as independent. They are not quite (they share the fit): the
    residual's projection makes them slightly negatively dependent, which thins the top-``K``
    sum's tail (``tests/diagnostics/attribution/test_baseline.py`` measures the false-alarm
    rate under noise alone at or below the designed one).

    With a tachometer on both records (``use_phase``) the complex amplitudes are compared: the
    carrier angle fixes the phase of every grid line (the gear train is a rigid kinematic
    chain), and a modulation in quadrature with a line changes its phase more than its
    magnitude; the gain is then complex (a constant phase offset between the records' angles).

    Parameters
    ----------
    record, baseline : FamilyAnalysis
        The family analyses of the record and of its baseline (the same gear set's orders).
    member_label : str
        The held member, for the evidence's labels.
    use_phase : bool
        Compare complex amplitudes (both records order-tracked from a tachometer).
    settings : DiagnosisSettings
    """
    mesh_order = record.orders.mesh
    lines = grid_bands(record, baseline, settings)
    a, b = (lines.a, lines.b) if use_phase or common_angle else (np.abs(lines.a), np.abs(lines.b))
    ratio = settings.baseline_speed_tolerance if speed_ratio is None or not \
        math.isfinite(speed_ratio) else abs(speed_ratio - 1.0)
    fit = fit_common_gain(a, b, lines.offsets, lines.noise_a, lines.noise_b, band=lines.band,
                          slope_scale=slope_scale(ratio, settings),
                          shifts=lines.shifts if common_angle and not use_phase else None)
    orders = lines.orders
    delta = np.abs(fit.residual)
    z = fit.z
    above_floor = delta >= lines.floor
    changed = above_floor & (z >= settings.baseline_min_z)
    y = np.where(above_floor, exp_equivalent(z, use_phase or common_angle), 0.0)
    m = int(orders.size)
    energy = best_top_sum(y, settings.energy_top_k)
    strongest = 10.0 * math.log10(float(y[changed].max())) if changed.any() else -math.inf
    p_noise = min(noise_probability(strongest, m), energy.p_noise)
    log10_p = min(log10_noise_probability(strongest, m), energy.log10_p_noise)
    rule = "changed lines" if int(changed.sum()) >= settings.baseline_min_lines else \
        "summed change" if energy.p_noise <= settings.energy_false_alarm else None
    summed = np.argsort(-y, kind="stable")[:energy.k] if rule == "summed change" else []
    shown = sorted(set(np.flatnonzero(changed)) | set(summed), key=lambda i: -y[i])
    evidence = [_line_evidence(float(orders[i]), lines.harmonics[lines.band[i]], mesh_order,
                               float(delta[i]), float(z[i]), member_label, settings)
                for i in shown[:settings.evidence_lines]]
    if rule == "summed change":
        evidence.insert(0, Evidence(
            order=float(orders[summed[0]]),
            family=f"summed change of the {energy.k} strongest grid lines H_m + k "
                   f"({member_label} run-out)",
            amplitude=float(np.sqrt(np.sum(delta[summed] ** 2))),
            snr_db=round(10.0 * math.log10(energy.total), 2), kind="summed-power",
            lines=int(energy.k), p_noise=float(f"{energy.p_noise:.3g}")))
    total = float(np.sum(np.abs(fit.fitted) ** 2))
    rel = math.sqrt(float(np.sum(delta ** 2)) / total) if total > 0 else 0.0
    return BaselineChange(tuple(evidence), rel, rule is not None, m, fit, int(changed.sum()), rule,
                          p_noise, log10_p, lines.harmonics)


def _line_evidence(order: float, harmonic: int, mesh_order: float, amplitude: float, z: float,
                   member_label: str, settings: DiagnosisSettings) -> Evidence:
    """One grid line's change as an evidence entry (``snr_db``: ``20 log10 z``, capped)."""
    centre = harmonic * mesh_order
    sign = "+" if order >= centre else "-"
    snr = 20.0 * math.log10(max(z, 1e-300))
    name = "H_m" if harmonic == 1 else f"{harmonic} H_m"
    return Evidence(order=order, family=f"change of {name} {sign} {abs(order - centre):g} "
                    f"({member_label} run-out)", amplitude=amplitude,
                    snr_db=round(min(snr, settings.baseline_snr_cap_db), 2),
                    kind="baseline-change")


def comparison_summary(change: BaselineChange, mesh_order: float, use_phase: bool,
                       speed_ratio: float | None = None) -> BaselineComparison:
    """The report's account of the comparison (:class:`~diagnostics.report.BaselineComparison`)."""
    fit = change.fit
    gain = fit.gain if fit is not None else 1.0 + 0j
    slope = fit.slope if fit is not None else 0.0
    return BaselineComparison(
        gain_ratio=round(abs(gain), 6),
        gain_phase_deg=round(math.degrees(math.atan2(gain.imag, gain.real)), 4) if use_phase
        else None,
        slope_per_order=round(slope / mesh_order, 8),
        speed_ratio=round(speed_ratio, 6) if speed_ratio is not None and math.isfinite(speed_ratio)
        else None,
        lines_compared=change.lines_compared, relative_change=round(change.relative_change, 8),
        changed_lines=change.changed_lines, phase_compared=use_phase)


def gain_warning(comparison: BaselineComparison,
                 settings: DiagnosisSettings = DEFAULT_SETTINGS) -> str | None:
    """A note when the record is louder or quieter than its baseline by more than
    ``baseline_gain_note``: an observation of the operating point or the sensor, never a fault."""
    g = comparison.gain_ratio
    if abs(g - 1.0) <= settings.baseline_gain_note:
        return None
    louder = "louder" if g > 1.0 else "quieter"
    return (f"the record is {100 * abs(g - 1.0):.1f} % {louder} than its baseline: another load "
            "or a remounted sensor; taken out before the held member is judged")


#: Why a held member is not judged when only the lines' magnitudes can be compared. In the
#: simulator a held ring's run-out leaves its magnitudes' shape 11-12 dB under its complex
#: shape change (a 20 um run-out at 50 dB: 16 dB over the lines' noise, against 28 dB with the
#: phases): a healthy-looking record says nothing of the held member then.
MAGNITUDES_ONLY = ("only line magnitudes can be compared without a carrier tachometer on both "
                   "records; a held member's run-out that moves the lines' phases is not seen")

#: Why a held member is not judged when the phases are compared up to a fitted carrier-angle
#: offset (an input-shaft tachometer, or none, on either record): the offset turns line
#: ``l H_m + k`` by ``k delta``, and the part of a run-out's change that is such a phase (in the
#: simulator most of a held ring's) is taken out with it.
OFFSET_UNKNOWN = ("the records' carrier angles are compared only up to an offset without a "
                  "carrier tachometer on both; the part of a held member's run-out that turns "
                  "the lines by a phase growing evenly across the band is taken out with it")


@dataclass(frozen=True)
class HeldMemberJudgement:
    """The held members' attributions (against a baseline) and what could not be judged
    (``unjudged``: member and reason, for the report's field of that name); ``comparison``:
    the baseline comparison for the report (None without a baseline or a held member),
    ``warnings``: its notes (a gain well away from 1)."""

    attributions: tuple[Attribution, ...]
    ambiguities: tuple[str, ...]
    unjudged: tuple[tuple[str, str], ...] = ()
    comparison: BaselineComparison | None = None
    warnings: tuple[str, ...] = ()


def judge_held_members(record: FamilyAnalysis, baseline: FamilyAnalysis | None,
                       use_phase: bool = True,
                       settings: DiagnosisSettings = DEFAULT_SETTINGS, *,
                       speed_ratio: float | None = None,
                       common_angle: bool = False) -> HeldMemberJudgement:
    """Each held member: a baseline-change attribution, or the statement that it cannot be judged.

    The confidence of a change is one minus the chance that noise gives its detecting statistics
    (:attr:`BaselineChange.p_noise`), its ``score_log10_p_noise`` that chance's ``log10``,
    unsaturated. Without a carrier tachometer on both records (``use_phase`` False) the
    complex amplitudes are compared up to a fitted carrier-angle offset when both are
    order-tracked on a common shaft angle (``common_angle``), else the magnitudes; either way a
    held member with no change is reported unjudged (:data:`OFFSET_UNKNOWN`,
    :data:`MAGNITUDES_ONLY`): its run-out is mostly a phase that grows across the band, which
    neither comparison fully keeps. ``speed_ratio`` (the record's mean speed over the
    baseline's) bounds the fitted slopes (:func:`slope_scale`) and is reported.
    """
    attributions: list[Attribution] = []
    ambiguities: list[str] = []
    unjudged: list[tuple[str, str]] = []
    comparison, notes = None, []
    for m in record.orders.held:
        if baseline is None:
            ambiguities.append(
                f"a run-out of the {m} (the held member) moves no line to a new order "
                f"(H_{m[0]}/c = {record.orders.members[m]:g}): it cannot be judged without a "
                "baseline record of the same gearbox")
            unjudged.append((m, f"held member (H_{m[0]}/c = {record.orders.members[m]:g}): its "
                                "run-out moves no line off the whole-order grid; a baseline "
                                "record of the same gearbox would judge it"))
            continue
        change = baseline_change(record, baseline, m, use_phase, settings,
                                 common_angle=common_angle, speed_ratio=speed_ratio)
        if comparison is None:
            comparison = comparison_summary(change, record.orders.mesh, use_phase or common_angle,
                                            speed_ratio)
            notes = [n for n in (gain_warning(comparison, settings),) if n]
        if change.changed:
            attributions.append(Attribution(
                source=m, planet=None, confidence=round(1.0 - change.p_noise, 4),
                modulation="am", evidence=change.lines, method="baseline-change",
                score_log10_p_noise=round(change.log10_p_noise, 4)))
        elif not use_phase:
            unjudged.append((m, OFFSET_UNKNOWN if common_angle else MAGNITUDES_ONLY))
    return HeldMemberJudgement(tuple(attributions), tuple(ambiguities), tuple(unjudged),
                               comparison, tuple(notes))
