"""The held member against a baseline record: changes of the healthy grid lines.

A run-out of the held member (the ring with the ring fixed: ``H_r/c = 1``) modulates its meshes
at whole carrier orders, so it moves no line to a new order: it can only show as a change of the
grid lines ``H_m + k`` against a healthy record of the same gearbox at the same operating point.
Without such a record the report says the member cannot be judged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from diagnostics.attribution.families import FamilyAnalysis
from diagnostics.attribution.line_statistics import noise_probability
from diagnostics.report import Attribution, Evidence
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings


@dataclass(frozen=True)
class BaselineChange:
    """Grid lines that changed against the baseline record.

    ``lines``: the strongest changes as evidence; ``relative_change``: the RMS change of all the
    lines compared over their RMS in the baseline; ``lines_compared``: how many were compared
    (the number of chances noise had); ``changed``: enough lines changed to report a run-out.
    """

    lines: tuple[Evidence, ...]
    relative_change: float
    changed: bool
    lines_compared: int = 0


def baseline_change(record: FamilyAnalysis, baseline: FamilyAnalysis, member_label: str,
                    use_phase: bool = True,
                    settings: DiagnosisSettings = DEFAULT_SETTINGS) -> BaselineChange:
    """Compare the healthy-grid lines ``H_m + k`` of a record with those of its baseline.

    The lines within the planet-pass spread (``|k| <=``
    :meth:`~diagnostics.settings.DiagnosisSettings.max_shift`) are compared. A line counts as
    changed when it moved by at least ``baseline_min_change`` of the mesh line and
    ``baseline_min_z`` times the combined noise of the two records. With a tachometer on both
    records (``use_phase``) the complex amplitudes are compared: the carrier angle fixes the phase
    of every grid line (the gear train is a rigid kinematic chain), and a modulation in quadrature
    with a line changes its phase more than its magnitude.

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
    a_fit, b_fit = record.fit, baseline.fit
    mesh_order = record.orders.mesh
    span = settings.max_shift(record.orders.n_planets)
    m_a, m_b = a_fit.transform_length, b_fit.transform_length
    r_a, r_b = a_fit.revolutions, b_fit.revolutions
    noise = math.hypot(a_fit.harmonics[1].bin_noise / m_a, b_fit.harmonics[1].bin_noise / m_b)
    sigma = 2.0 * noise
    lines, moved, total, compared = [], 0.0, 0.0, 0
    for h in range(math.ceil(mesh_order - span), math.floor(mesh_order + span) + 1):
        a = 2.0 * a_fit.dft[h * r_a] / m_a
        b = 2.0 * b_fit.dft[h * r_b] / m_b
        compared += 1
        total += abs(b) ** 2
        delta = abs(a - b) if use_phase else abs(abs(a) - abs(b))
        moved += delta * delta
        if (delta >= settings.baseline_min_change * a_fit.mesh_amplitude
                and delta >= settings.baseline_min_z * sigma):
            snr = 20.0 * math.log10(delta / max(sigma, 1e-300))
            sign = "+" if h >= mesh_order else "-"
            lines.append(Evidence(order=float(h), family=f"change of H_m {sign} "
                                  f"{abs(h - mesh_order):g} ({member_label} run-out)",
                                  amplitude=delta,
                                  snr_db=round(min(snr, settings.baseline_snr_cap_db), 2),
                                  kind="baseline-change"))
    rel = math.sqrt(moved / total) if total > 0 else 0.0
    strongest = sorted(lines, key=lambda e: e.snr_db, reverse=True)[:settings.evidence_lines]
    return BaselineChange(tuple(strongest), rel, len(lines) >= settings.baseline_min_lines,
                          compared)


@dataclass(frozen=True)
class HeldMemberJudgement:
    """The held members' attributions (against a baseline) and what could not be judged
    (``unjudged``: member and reason, for the report's field of that name)."""

    attributions: tuple[Attribution, ...]
    ambiguities: tuple[str, ...]
    unjudged: tuple[tuple[str, str], ...] = ()


def judge_held_members(record: FamilyAnalysis, baseline: FamilyAnalysis | None,
                       use_phase: bool = True,
                       settings: DiagnosisSettings = DEFAULT_SETTINGS) -> HeldMemberJudgement:
    """Each held member: a baseline-change attribution, or the statement that it cannot be judged.

    The confidence of a change is one minus the chance that noise gives its strongest changed
    line among all the lines compared (:func:`~diagnostics.attribution.line_statistics.
    noise_probability`).
    """
    attributions: list[Attribution] = []
    ambiguities: list[str] = []
    unjudged: list[tuple[str, str]] = []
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
        if change.changed:
            strongest = max(e.snr_db for e in change.lines)
            confidence = 1.0 - noise_probability(strongest, change.lines_compared)
            attributions.append(Attribution(
                source=m, planet=None, confidence=round(confidence, 4), modulation="am",
                evidence=change.lines, method="baseline-change"))
    return HeldMemberJudgement(tuple(attributions), tuple(ambiguities), tuple(unjudged))
