"""A fixed, named and ordered feature vector of one diagnosis, for a learned classifier.

The features are what the rule-based attribution looks at, as numbers rather than verdicts, so
that a classifier can weigh them differently. None depends on the number of planets ``N`` by its
length or meaning: per member (sun, ring, planet, in that order) the same twelve figures, then
the record-level ones. :data:`FEATURE_NAMES` is the order; a saved model carries it and is
refused when it differs (:mod:`diagnostics.learned.model`).

Per member ``m`` (from the diagnosis's :class:`~diagnostics.attribution.families.FamilyEvidence`,
the method of :mod:`diagnostics.attribution.families`, Inalpolat & Kahraman 2010 Sections 3-4):

==================================  ===============================================================
``m_judgeable``                     1 when the member's run-out shows as a family of its own (0:
                                    the held member, whose lines stay on the healthy grid).
``m_strongest_first_order_snr_db``  The strongest first-order (``n = 1``) line over its local
                                    floor, dB (0 when the family has no line).
``m_strongest_snr_db``              The strongest line of any sideband order, dB (0: none).
``m_log10_energy_ratio``            ``log10 E``, ``E`` the family's significant power over the
                                    mesh line's (:attr:`FamilyEvidence.energy_ratio`; floored at
                                    ``1e-12``: -12 for a family without a significant line).
``m_family_snr_db``                 ``10 log10(1 + sum z^2)`` over the significant first-order
                                    lines, ``z`` each line's amplitude over its local floor: the
                                    family's summed power over noise (0: none significant).
``m_neg_log10_p_noise``             ``-log10 p``, ``p`` the chance that noise alone gives such a
                                    family (clipped to ``[1e-300, 1]``: 0 to 300).
``m_significant_lines``             Lines at least ``significant_line_db`` above their floor.
``m_significant_fraction``          The same over the lines tested (0 when none is tested): the
                                    count without its dependence on ``N`` (``|k| <= 2N + 2``).
``m_detected``                      1 when the family passes the detector (:func:`~diagnostics.
                                    attribution.families.detection`).
``m_top_share_ratio``               Planet separation (McFadden 1991): the largest planet window's
                                    share of the family band's energy times ``N`` (1: even, as a
                                    sun or ring run-out; up to ``N``: one planet). 1 when the
                                    planets' positions are unknown (no tachometer, held carrier).
``m_share_contrast``                The largest share over the runner-up's (clipped at 100; 1 as
                                    above).
``m_fm_fraction``                   The phase-modulated share of the family envelope's projection
                                    on the healthy envelope, planet-separated (McFadden 1986; 0:
                                    pure AM, 1: pure FM; 0.5 when unknown).
==================================  ===============================================================

The separation is computed for every judgeable family from its first-harmonic *candidate* lines
(not only the significant ones, which a family below the detector does not have), with the
diagnosis's own :func:`~diagnostics.attribution.planet_separation.separated_analysis`.

Record level: the condition indicators of the synchronous average that do not scale with the
vibration's level (``kurtosis``, ``crest_factor``, ``fm0``, ``fm4``, ``m6a``, ``m8a``,
``energy_ratio``; :mod:`diagnostics.orders.indicators`; ``rms`` is left out: it measures load and
speed, not a fault, and would teach a classifier the operating points of its training set), then
``tachometer`` (1 when the speed came from a tachometer).

References
----------
.. [1] M. Inalpolat, A. Kahraman, "A dynamic model to predict modulation sidebands of a planetary
   gear set having manufacturing errors", J. Sound Vib. 329 (2010) 371-393.
.. [2] P.D. McFadden, "A technique for calculating the time domain averages of the vibration of
   the individual planet gears and the sun gear in an epicyclic gearbox", J. Sound Vib. 144
   (1991) 163-172.
"""

from __future__ import annotations

import math

import numpy as np

from diagnostics.attribution.families import MEMBERS, FamilyEvidence
from diagnostics.attribution.planet_separation import PlanetView, separated_analysis
from diagnostics.diagnosis import Diagnosis, GearContext
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings

#: The per-member figures, in order (each prefixed with the member's name).
MEMBER_FEATURES = (
    "judgeable", "strongest_first_order_snr_db", "strongest_snr_db", "log10_energy_ratio",
    "family_snr_db", "neg_log10_p_noise", "significant_lines", "significant_fraction", "detected",
    "top_share_ratio", "share_contrast", "fm_fraction",
)
#: The condition indicators used, in order (:data:`~diagnostics.orders.indicators.INDICATOR_KEYS`
#: without ``rms``).
INDICATOR_FEATURES = ("kurtosis", "crest_factor", "fm0", "fm4", "m6a", "m8a", "energy_ratio")
#: Every feature's name, in the order of :func:`diagnosis_features`.
FEATURE_NAMES: tuple[str, ...] = (
    *(f"{m}_{f}" for m in MEMBERS for f in MEMBER_FEATURES),
    *(f"indicator_{k}" for k in INDICATOR_FEATURES),
    "tachometer",
)
#: Floor of ``energy_ratio`` before its logarithm.
ENERGY_FLOOR = 1e-12
#: Ceiling of ``share_contrast`` (a family in one window only has an unbounded contrast).
MAX_SHARE_CONTRAST = 100.0


def diagnosis_features(diagnosis: Diagnosis, context: GearContext,
                       settings: DiagnosisSettings = DEFAULT_SETTINGS) -> np.ndarray:
    """The feature vector of one diagnosis, in the order of :data:`FEATURE_NAMES`.

    Parameters
    ----------
    diagnosis : Diagnosis
        From :func:`diagnostics.diagnosis.diagnose`.
    context : GearContext
        The gear context it was diagnosed with (the planets' angles and the offset of planet 1
        from the tachometer pulse, for the planet separation).
    settings : DiagnosisSettings
        The settings it was diagnosed with.

    Returns
    -------
    ndarray of float, shape (len(FEATURE_NAMES),)
        Every value finite.
    """
    report = diagnosis.report
    signal = diagnosis.angle_signal
    rotating = report.record.reference_shaft == "carrier"
    view = None
    if report.record.speed_source == "tachometer" and rotating and context.gearset.n_planets > 1:
        view = PlanetView(context.gearset.planet_angles_rad, context.planet1_offset_deg / 360.0)
    values: list[float] = []
    for member in MEMBERS:
        values.extend(_member_features(diagnosis.families[member], signal, report.orders.mesh,
                                       view, settings))
    values.extend(report.indicators[k] for k in INDICATOR_FEATURES)
    values.append(1.0 if report.record.speed_source == "tachometer" else 0.0)
    out = np.asarray(values, dtype=float)
    # A degenerate indicator (a record without a difference signal) must not poison a model.
    return np.nan_to_num(out, nan=0.0, posinf=1e300, neginf=-1e300)


def _member_features(family: FamilyEvidence, signal, mesh_order: float, view: PlanetView | None,
                     settings: DiagnosisSettings) -> list[float]:
    readings = family.readings
    first = [r.snr_db for r in readings if r.candidate.n == 1]
    tested = len(readings)
    p = min(max(family.p_noise, 1e-300), 1.0)
    ratio, contrast, fm = 1.0, 1.0, 0.5
    orders = sorted({r.candidate.order for r in readings if r.candidate.harmonic == 1})
    if view is not None and family.judgeable and orders:
        revolutions = int(round(signal.revolutions))
        x = np.asarray(signal.signal[: revolutions * signal.samples_per_rev], dtype=float)
        shares, am, fm_energy = separated_analysis(x, revolutions, signal.start_rev, mesh_order,
                                                   view, orders, settings)
        ordered = sorted(shares, reverse=True)
        ratio = ordered[0] * len(shares)
        contrast = min(ordered[0] / ordered[1], MAX_SHARE_CONTRAST) if ordered[1] > 0 \
            else MAX_SHARE_CONTRAST
        fm = fm_energy / (am + fm_energy) if am + fm_energy > 0 else 0.5
    return [
        1.0 if family.judgeable else 0.0,
        max(first, default=0.0),
        max((r.snr_db for r in readings), default=0.0),
        math.log10(max(family.energy_ratio, ENERGY_FLOOR)),
        10.0 * math.log10(1.0 + sum(10.0 ** (r.snr_db / 10.0) for r in family.significant
                                    if r.candidate.n == 1)),
        max(0.0, -math.log10(p)),
        float(len(family.significant)),
        len(family.significant) / tested if tested else 0.0,
        1.0 if family.detected else 0.0,
        ratio, contrast, fm,
    ]
