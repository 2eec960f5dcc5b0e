"""From detected families to the report's attributions, coincidences handled (step 6).

Several families. Candidates of two members closer than ``merge_bins`` are fitted as one shared
line (:mod:`diagnostics.attribution.families`); a member detected only through lines it shares with
a member detected on its own is explained by that member, and only first-order lines detect, so one
fault's lines do not make a second attribution; a family whose lines stand no higher than a
stronger detected family's intermodulation and spreading explain is not detected
(:func:`~diagnostics.attribution.families.explained_families`) and gets a note in the ambiguities.
Every member detected on its own is reported (double faults stay visible). Members whose families
coincide (the same fractional orders, ``Z_s = Z_p``) are told apart by the planet-pass windows when
a tachometer gives them (a planet run-out lives in one planet's window, a sun run-out in all), else
reported as a split: one attribution per member, each naming the others in ``coincides_with``.
Here a confidence is the detection probability of the family (one minus the chance that noise
explains its evidence); the report calibrates it and shares it among a split's members
(:func:`diagnostics.diagnosis.reported_confidence`). An attribution carries the evidence that made it
(:func:`~diagnostics.attribution.families.evidence_of`); a family with none is not attributed.
Members the record cannot judge (a family with every line on the whole-order grid) are listed by
:func:`unjudged_members`. The caller ranks the attributions: most confident first and, between
equally confident ones, strongest evidence first (the noise p-value of any clear family rounds to
1, so the ranking falls to the SNR of its strongest line).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from diagnostics.attribution.families import (
    FamilyAnalysis,
    FamilyEvidence,
    MemberOrders,
    coinciding,
    evidence_of,
)
from diagnostics.attribution.planet_separation import (
    EnvelopeAnalysis,
    modulation_kind,
    named_planet,
)
from diagnostics.report import Attribution
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings


@dataclass(frozen=True)
class AttributionResult:
    """The attributions of the detected families and the coincidences met on the way."""

    attributions: tuple[Attribution, ...]
    ambiguities: tuple[str, ...]
    unjudged: tuple[tuple[str, str], ...] = ()


def attribute_families(analysis: FamilyAnalysis,
                       envelope_of: Callable[[FamilyEvidence], EnvelopeAnalysis],
                       planet_known: bool,
                       settings: DiagnosisSettings = DEFAULT_SETTINGS) -> AttributionResult:
    """Attributions of the judgeable members whose families are detected (module docstring).

    Parameters
    ----------
    analysis : FamilyAnalysis
        The record's families (:func:`diagnostics.attribution.families.family_evidence`).
    envelope_of : callable
        The envelope analysis of a family (:func:`diagnostics.attribution.planet_separation.
        envelope_analysis` bound to the record), computed for the detected families only.
    planet_known : bool
        Whether the planets' positions are known (a tachometer on a turning carrier): only then
        can a planet be named or coinciding families be told apart.
    settings : DiagnosisSettings
    """
    families, orders = analysis.families, analysis.orders
    attributions: list[Attribution] = []
    ambiguities = [*coincidence_notes(orders, settings), *explained_notes(analysis)]
    detected = [m for m in orders.judgeable if families[m].detected]
    # A member seen only through lines it shares with another member that stands out on its own
    # is explained by that member (e.g. 3 H_p/c within half a bin of H_r/c): not a second fault.
    alone = [m for m in detected if families[m].detected_on_its_own]
    detected = [m for m in detected if m in alone or not alone]
    handled: set[str] = set()
    for m in detected:
        if m in handled:
            continue
        partners = [o for o in detected if o != m and orders.coincide(m, o)]
        env = envelope_of(families[m])
        group = [m, *partners]
        handled.update(group)
        if not partners:
            attributions.append(attribution_from(families[m], env, 1.0, planet_known,
                                                 settings=settings))
            continue
        decided = decide_by_localisation(group, env, planet_known, settings)
        if decided is not None:
            ambiguities.append(f"{' and '.join(group)} families coincide; the planet-pass "
                               f"windows show the modulation in "
                               f"{'one planet' if decided == 'planet' else 'every planet'}, "
                               f"so it is attributed to the {decided}")
            attributions.append(attribution_from(
                families[m], env, 1.0, planet_known, decided, settings).model_copy(update={
                    "coincides_with": tuple(g for g in group if g != decided),
                    "decided_by": "planet-pass windows"}))
        else:
            ambiguities.append(f"the {' and '.join(group)} sideband families coincide: these lines "
                               f"could come from either ({_how_to_tell(group, orders)}); the "
                               "attribution is split between them, each at the family's "
                               "detection probability")
            attributions.extend(attribution_from(
                families[g], env, 1.0, planet_known, g, settings).model_copy(update={
                    "coincides_with": tuple(o for o in group if o != g)}) for g in group)
    # No confidence without evidence: a family whose detection left nothing to show is not an
    # attribution (evidence_of gives every detection its lines or its summed power).
    attributions = [a for a in attributions if a.evidence]
    return AttributionResult(tuple(attributions), tuple(ambiguities),
                             unjudged_members(analysis, settings))


def unjudged_members(analysis: FamilyAnalysis, settings: DiagnosisSettings = DEFAULT_SETTINGS,
                     ) -> tuple[tuple[str, str], ...]:
    """Members other than the held one whose run-out this record cannot show as a family.

    Every member, when no mesh harmonic is present (:func:`~diagnostics.attribution.families.
    mesh_present`): no line can carry evidence. Otherwise a member whose every candidate line
    ``l H_m + s n H_x/c + k`` lies within half a resolution bin of the healthy grid
    ``l H_m + k`` (``H_x/c`` a whole number, e.g. ``Z_r`` a multiple of ``Z_p``, or a fraction
    closer to a whole order than half a bin of this record) and is dropped, so no fitted line
    can reveal the run-out; a member whose family is closer to the grid than the record resolves
    (:meth:`~diagnostics.attribution.families.MemberOrders.in_record`) likewise (the held
    member is :func:`~diagnostics.attribution.baseline.judge_held_members`' to report).
    """
    orders = analysis.orders
    out = []
    # A fit-less analysis (families given directly) says nothing about the mesh.
    present = analysis.fit.mesh_present if analysis.fit is not None else {}
    weak_mesh = bool(present) and not any(present.values())
    for m, h in orders.members.items():
        if m in orders.held:
            continue
        if analysis.families[m].judgeable:
            if weak_mesh:
                # The record showed its machine (the speed stage's check), but no mesh harmonic
                # stands out enough to carry a family: "healthy" would claim what it cannot see.
                level = 20.0 * math.log10(settings.harmonic_presence_factor)
                out.append((m, "no mesh harmonic of this record stands out enough to carry "
                               "sidebands (its strongest grid line within N orders is under "
                               f"{level:.1f} dB over its band's median): a run-out's sidebands "
                               "would lie under the noise; record with less noise or nearer "
                               "the mesh"))
            continue
        if m in orders.unresolved:
            d = orders.unresolved[m]
            out.append((m, f"H_{m[0]}/c = {h:.4f} lies {d:.4f} orders from a whole order, closer "
                           f"than this record's {orders.revolutions:.0f} revolutions resolve "
                           f"from the healthy grid's far stronger lines "
                           f"({separating_revolutions(d, settings)} would separate them): "
                           "record a longer run"))
            continue
        why = ("is a whole order" if abs(h - round(h)) < 1e-9 else
               f"is within half a resolution bin ({0.5 / analysis.fit.revolutions:.4f} orders) "
               "of a whole order in this record")
        out.append((m, f"H_{m[0]}/c = {h:.4f} {why}: every line of its family falls on the "
                       "healthy whole-order grid, so its run-out shows no line of its own"))
    return tuple(out)


def explained_notes(analysis: FamilyAnalysis) -> list[str]:
    """One note per family whose lines stand out of the local noise but not above what a
    stronger detected family explains of them (:func:`~diagnostics.attribution.families.
    explained_families`): not attributed, and said so."""
    notes = []
    for f in analysis.families.values():
        if f.explained_by_family is None:
            continue
        best = max((r.snr_db for r in f.readings if r.plausible and r.candidate.n == 1),
                   default=-math.inf)
        notes.append(f"the {f.member} family's lines stand out of the local noise, but no higher "
                     f"than the {f.explained_by_family} family's intermodulation and spreading "
                     f"explain (its clearest first-order line {best:.1f} dB over that floor): "
                     f"not a second fault")
    return notes


def coincidence_notes(orders: MemberOrders, settings: DiagnosisSettings = DEFAULT_SETTINGS,
                      ) -> list[str]:
    """One note per pair of judgeable members whose families coincide: by the gear set
    (``Z_s = Z_p``), or in this record (closer than it resolves, with the revolutions that would
    separate them)."""
    judgeable = orders.judgeable
    notes = []
    for i, a in enumerate(judgeable):
        for b in judgeable[i + 1:]:
            if not orders.coincide(a, b):
                continue
            note = (f"{a} and {b} sideband families coincide (H_{a[0]}/c = "
                    f"{orders.members[a]:.4f}, H_{b[0]}/c = {orders.members[b]:.4f})")
            if not coinciding(orders.members, a, b):
                d = orders.separation(a, b)
                note += (f" in this record: their fractional orders are {d:.4f} orders apart, "
                         f"closer than its {orders.revolutions:.0f} revolutions resolve "
                         f"({separating_revolutions(d, settings)} would separate them)")
            notes.append(note)
    return notes


def separating_revolutions(distance: float, settings: DiagnosisSettings = DEFAULT_SETTINGS) -> int:
    """Revolutions that put two lines ``distance`` orders apart ``separation_bins`` bins apart."""
    return math.ceil(settings.separation_bins / distance - 1e-9)


def _how_to_tell(group: list[str], orders: MemberOrders) -> str:
    """What would tell coinciding members apart: a tachometer's planet-pass windows (a planet and
    one other member), a longer record (families that coincide only in this record)."""
    ways = []
    if "planet" in group and len(group) == 2:
        ways.append("a once-per-turn carrier tachometer would let the planet-pass windows tell "
                    "them apart")
    if not all(coinciding(orders.members, a, b) for a in group for b in group if a != b):
        ways.append("a longer record would separate them")
    return "; ".join(ways) or "nothing in a record of this gear set tells them apart"


def decide_by_localisation(group: list[str], env: EnvelopeAnalysis, planet_known: bool,
                           settings: DiagnosisSettings = DEFAULT_SETTINGS) -> str | None:
    """A planet or the other member (sun or ring), when their families coincide, from where the
    modulation lives: one planet's window, or every planet's alike (a sun's or a turning ring's
    run-out modulates every planet's mesh with it)."""
    if not planet_known or env.planet_shares is None or len(group) != 2 or "planet" not in group:
        return None
    other = next(g for g in group if g != "planet")
    shares = np.sort(np.asarray(env.planet_shares))[::-1]
    n = shares.size
    # One planet standing out from every other (the rule that names the planet) is a planet
    # run-out; shares all close to 1/N are the sun's.
    if n > 1 and shares[0] > settings.planet_share_factor * shares[1]:
        return "planet"
    if shares[0] < settings.sun_share_factor / n:
        return other
    return None


def attribution_from(family: FamilyEvidence, envelope: EnvelopeAnalysis,
                     share_of_confidence: float, planet_known: bool, source: str | None = None,
                     settings: DiagnosisSettings = DEFAULT_SETTINGS) -> Attribution:
    """The report entry of a detected family, attributed to ``source`` (default its member)."""
    source = source or family.member
    planet = None
    if source == "planet" and planet_known:
        planet = named_planet(envelope.planet_shares, settings)
    # share_of_confidence: 1 except for callers that still scale it (a detection probability
    # is not shared between coinciding members: the split is in ``coincides_with``).
    confidence = (1.0 - family.p_noise) * share_of_confidence
    return Attribution(
        source=source, planet=planet, confidence=round(confidence, 4),
        modulation=modulation_kind(envelope.fm_fraction, settings),
        evidence=evidence_of(family, settings.evidence_lines),
        planet_shares=None if envelope.planet_shares is None
        else tuple(round(s, 4) for s in envelope.planet_shares),
        fm_fraction=round(envelope.fm_fraction, 4),
        score_log10_p_noise=round(family.log10_p_noise, 4)
        if math.isfinite(family.log10_p_noise) else None,
        unexplained_margin_db=None if family.unexplained_margin_db is None
        else round(family.unexplained_margin_db, 2))
