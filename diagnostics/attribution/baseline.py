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

from diagnostics.attribution.families import FamilyAnalysis
from diagnostics.attribution.line_statistics import (
    best_top_sum,
    log10_noise_probability,
    noise_probability,
)
from diagnostics.report import Attribution, BaselineComparison, Evidence
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings


@dataclass(frozen=True)
class GainFit:
    """The record's grid lines as the baseline's times a common gain and slope, and the rest.

    The model of line ``k`` (order ``h_k``, offset ``u_k = (h_k - H_m) / H_m``) is
    ``a_k = g (1 + s u_k) b_k + e_k`` (:func:`fit_common_gain`). ``gain`` is ``g`` (complex with
    phases, real without), ``slope`` ``s`` (real: the slope of the transfer path's magnitude),
    ``residual`` ``a_k - g (1 + s u_k) b_k``, ``z`` each residual over its own noise
    (``z_k^2 ~ Exp(1)`` under noise alone, less the part the fit absorbed), ``fitted``
    ``g (1 + s u_k) b_k``.
    """

    gain: complex
    slope: float
    residual: np.ndarray
    z: np.ndarray
    fitted: np.ndarray


def _model(p: np.ndarray, b: np.ndarray, u: np.ndarray, complex_gain: bool
           ) -> tuple[np.ndarray, np.ndarray]:
    """``g (1 + s u) b`` and its derivatives by the real parameters ``(Re g, [Im g,] s)``."""
    g = complex(p[0], p[1]) if complex_gain else complex(p[0])
    shape = (1.0 + p[-1] * u) * b
    columns = [shape, 1j * shape] if complex_gain else [shape]
    return g * shape, np.column_stack([*columns, g * u * b])


def _line_variance(p: np.ndarray, u: np.ndarray, noise_a: float, noise_b: float,
                   complex_gain: bool) -> np.ndarray:
    """``Sigma_k = sigma_a^2 + |g (1 + s u_k)|^2 sigma_b^2``: the noise of a line's residual."""
    g = complex(p[0], p[1]) if complex_gain else complex(p[0])
    return np.maximum(noise_a ** 2 + np.abs(g * (1.0 + p[-1] * u)) ** 2 * noise_b ** 2, 1e-300)


def _real(z: np.ndarray, complex_gain: bool) -> np.ndarray:
    """Complex rows as their real and imaginary parts (magnitudes: the real part only)."""
    return np.concatenate([z.real, z.imag]) if complex_gain else np.real(z)


def fit_common_gain(a: np.ndarray, b: np.ndarray, offsets: np.ndarray, noise_a: float,
                    noise_b: float, iterations: int = 6) -> GainFit:
    """Fit a common gain ``g`` and slope ``s`` of the lines ``a`` on ``b``, and judge the rest.

    The model is ``a_k = g (1 + s u_k) b_k + e_k``, ``u_k = (h_k - H_m) / H_m``: ``g`` a common
    gain (another load, a remounted sensor; complex for complex amplitudes, where its phase is a
    constant offset between the records' angles), ``s`` a real slope over the band (a speed a
    few per cent off moves the lines across the magnitude of the housing's transfer function).
    The slope is real on purpose: a phase slope across the lines (``Im s``) is what a held
    member's run-out makes (the odd part of its modulation across each planet's pass), and is
    left to be judged.

    The noise of ``e_k`` is that of ``a_k`` and that of ``b_k`` carried through the gain:
    ``Sigma_k = sigma_a^2 + |g (1 + s u_k)|^2 sigma_b^2`` (errors in the regressor, to first
    order: the lines that carry the fit stand far above the noise). The real parameters
    ``p = (Re g, Im g, s)`` (magnitudes: ``(g, s)``) minimise ``sum |e_k|^2 / Sigma_k``
    (Gauss-Newton from ``g = 1, s = 0``, the weights updated each step). With ``J`` the model's
    derivatives in real rows scaled by ``1 / sqrt(Sigma)`` (each real part of the scaled noise
    has variance 1/2), ``C = (J^T J)^-1 / 2`` is the parameters' covariance, and line ``k``'s
    residual (two real parts) has the covariance ``V_k = (Sigma_k / 2) I - G_k C G_k^T``
    (``G_k`` its unscaled rows of the derivatives): the fitted parameters' uncertainty carried to
    the line. Its statistic ``z_k^2 = r_k^T V_k^-1 r_k / 2`` is then ``Exp(1)`` (half a
    chi-square of 2 dof) under complex Gaussian noise, whatever share of the line the fit took:
    the designed false-alarm rate ``exp(-z^2)`` of one line holds for the residual too. For
    magnitudes (one real part, ``r_k^2 / V_k`` chi-square of 1 dof) ``P(z_k > z) = erfc(z)``,
    under ``exp(-z^2)``: the same bound.

    Parameters
    ----------
    a, b : ndarray
        The record's and the baseline's line amplitudes (complex, or real magnitudes).
    offsets : ndarray
        ``u_k = (h_k - H_m) / H_m`` of each line.
    noise_a, noise_b : float
        The complex noise standard deviation of one line of each record (``sqrt(E|e|^2)``,
        signal units).
    iterations : int
        Gauss-Newton steps.
    """
    a, b, u = np.asarray(a), np.asarray(b), np.asarray(offsets, dtype=float)
    complex_gain = np.iscomplexobj(a) or np.iscomplexobj(b)
    p = np.array([1.0, 0.0, 0.0] if complex_gain else [1.0, 0.0])
    for _ in range(max(iterations, 1)):
        fitted, jac = _model(p, b, u, complex_gain)
        sigma2 = _line_variance(p, u, noise_a, noise_b, complex_gain)
        scale = 1.0 / np.sqrt(sigma2)
        step = np.linalg.lstsq(_real(scale[:, None] * jac, complex_gain),
                               _real(scale * (a - fitted), complex_gain), rcond=None)[0]
        p = p + step
    fitted, jac = _model(p, b, u, complex_gain)
    gain = complex(p[0], p[1]) if complex_gain else complex(p[0])
    sigma2 = _line_variance(p, u, noise_a, noise_b, complex_gain)
    j = _real(jac / np.sqrt(sigma2)[:, None], complex_gain)
    cov = np.linalg.pinv(j.T @ j) / 2.0
    residual = a - fitted
    return GainFit(gain, float(p[-1]), residual,
                   _line_z(residual, jac, cov, sigma2, complex_gain), fitted)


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


def grid_lines(analysis: FamilyAnalysis, settings: DiagnosisSettings = DEFAULT_SETTINGS
               ) -> tuple[np.ndarray, np.ndarray, float]:
    """The grid lines ``H_m + k``, ``|k| <=`` :meth:`~diagnostics.settings.DiagnosisSettings.
    max_shift`, of a record: their orders, complex peak amplitudes ``2 X / M`` (signal units) and
    the complex noise standard deviation of one line (``2 sigma_bin / M``)."""
    fit, mesh_order = analysis.fit, analysis.orders.mesh
    span = settings.max_shift(analysis.orders.n_planets)
    m, r = fit.transform_length, fit.revolutions
    orders = np.arange(math.ceil(mesh_order - span), math.floor(mesh_order + span) + 1)
    return orders, 2.0 * fit.dft[orders * r] / m, 2.0 * fit.harmonics[1].bin_noise / m


def exp_equivalent(z: np.ndarray, complex_gain: bool) -> np.ndarray:
    """Each line's statistic as the ``Exp(1)`` power of the same noise tail: ``z^2`` for complex
    amplitudes (``z^2 ~ Exp(1)``), ``-ln erfc(z) = z^2 - ln erfcx(z)`` for magnitudes
    (``P(z_k > z) = erfc(z)``; the probability integral transform, written with the scaled
    ``erfcx`` so that a clear line keeps its value)."""
    z = np.asarray(z, dtype=float)
    return z ** 2 if complex_gain else z ** 2 - np.log(erfcx(z))


def baseline_change(record: FamilyAnalysis, baseline: FamilyAnalysis, member_label: str,
                    use_phase: bool = True,
                    settings: DiagnosisSettings = DEFAULT_SETTINGS) -> BaselineChange:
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
    orders, a, noise_a = grid_lines(record, settings)
    _, b, noise_b = grid_lines(baseline, settings)
    if not use_phase:
        a, b = np.abs(a), np.abs(b)
    fit = fit_common_gain(a, b, (orders - mesh_order) / mesh_order, noise_a, noise_b)
    delta = np.abs(fit.residual)
    z = fit.z
    above_floor = delta >= settings.baseline_min_change * record.fit.mesh_amplitude
    changed = above_floor & (z >= settings.baseline_min_z)
    y = np.where(above_floor, exp_equivalent(z, use_phase), 0.0)
    m = int(orders.size)
    energy = best_top_sum(y, settings.energy_top_k)
    strongest = 10.0 * math.log10(float(y[changed].max())) if changed.any() else -math.inf
    p_noise = min(noise_probability(strongest, m), energy.p_noise)
    log10_p = min(log10_noise_probability(strongest, m), energy.log10_p_noise)
    rule = "changed lines" if int(changed.sum()) >= settings.baseline_min_lines else \
        "summed change" if energy.p_noise <= settings.energy_false_alarm else None
    summed = np.argsort(-y, kind="stable")[:energy.k] if rule == "summed change" else []
    shown = sorted(set(np.flatnonzero(changed)) | set(summed), key=lambda i: -y[i])
    lines = [_line_evidence(float(orders[i]), mesh_order, float(delta[i]), float(z[i]),
                            member_label, settings) for i in shown[:settings.evidence_lines]]
    if rule == "summed change":
        lines.insert(0, Evidence(
            order=float(orders[summed[0]]),
            family=f"summed change of the {energy.k} strongest grid lines H_m + k "
                   f"({member_label} run-out)",
            amplitude=float(np.sqrt(np.sum(delta[summed] ** 2))),
            snr_db=round(10.0 * math.log10(energy.total), 2), kind="summed-power",
            lines=int(energy.k), p_noise=float(f"{energy.p_noise:.3g}")))
    total = float(np.sum(np.abs(fit.fitted) ** 2))
    rel = math.sqrt(float(np.sum(delta ** 2)) / total) if total > 0 else 0.0
    return BaselineChange(tuple(lines), rel, rule is not None, m, fit, int(changed.sum()), rule,
                          p_noise, log10_p)


def _line_evidence(order: float, mesh_order: float, amplitude: float, z: float,
                   member_label: str, settings: DiagnosisSettings) -> Evidence:
    """One grid line's change as an evidence entry (``snr_db``: ``20 log10 z``, capped)."""
    sign = "+" if order >= mesh_order else "-"
    snr = 20.0 * math.log10(max(z, 1e-300))
    return Evidence(order=order, family=f"change of H_m {sign} {abs(order - mesh_order):g} "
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
#: phases), and an unknown carrier-angle offset between the records (a phase linear in the
#: order) would take the same share out of the complex comparison: a healthy-looking record
#: says nothing of the held member then.
MAGNITUDES_ONLY = ("only line magnitudes can be compared without a carrier tachometer on both "
                   "records; a held member's run-out that moves the lines' phases is not seen")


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
                       speed_ratio: float | None = None) -> HeldMemberJudgement:
    """Each held member: a baseline-change attribution, or the statement that it cannot be judged.

    The confidence of a change is one minus the chance that noise gives its detecting statistics
    (:attr:`BaselineChange.p_noise`), its ``score_log10_p_noise`` that chance's ``log10``,
    unsaturated. Without phases (``use_phase`` False) a held member with no change is reported
    unjudged (:data:`MAGNITUDES_ONLY`): its run-out is mostly a phase that grows across the
    band, which magnitudes do not show. ``speed_ratio`` (the record's mean speed over the
    baseline's) is only reported.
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
        change = baseline_change(record, baseline, m, use_phase, settings)
        if comparison is None:
            comparison = comparison_summary(change, record.orders.mesh, use_phase, speed_ratio)
            notes = [n for n in (gain_warning(comparison, settings),) if n]
        if change.changed:
            attributions.append(Attribution(
                source=m, planet=None, confidence=round(1.0 - change.p_noise, 4),
                modulation="am", evidence=change.lines, method="baseline-change",
                score_log10_p_noise=round(change.log10_p_noise, 4)))
        elif not use_phase:
            unjudged.append((m, MAGNITUDES_ONLY))
    return HeldMemberJudgement(tuple(attributions), tuple(ambiguities), tuple(unjudged),
                               comparison, tuple(notes))
