"""From detected families to attributions: coincidences, localisation, shared confidence."""

from __future__ import annotations

import math

import pytest

from diagnostics.attribution.families import (
    Candidate,
    FamilyAnalysis,
    FamilyEvidence,
    LineReading,
    MemberOrders,
    SummedPower,
)
from diagnostics.attribution.planet_separation import EnvelopeAnalysis
from diagnostics.attribution.verdicts import (
    attribute_families,
    attribution_from,
    coincidence_notes,
    decide_by_localisation,
    unjudged_members,
)
from diagnostics.kinematics import GearSet


@pytest.mark.filterwarnings("ignore::diagnostics.kinematics.GeometryWarning")
def test_equal_sun_and_planet_teeth_make_their_families_coincide() -> None:
    """Z_s = Z_p = 31 with Z_r = 89: H_s/c = H_p/c = 89/31, the same fractional orders."""
    gs = GearSet(sun_teeth=31, planet_teeth=31, ring_teeth=89, n_planets=4)
    notes = coincidence_notes(MemberOrders.of(gs))
    assert notes == ["sun and planet sideband families coincide (H_s/c = 2.8710, "
                     "H_p/c = 2.8710)"]


def test_distinct_families_raise_no_coincidence() -> None:
    """80/30/140: H_s/c = 1.75 and H_p/c = 4.667 differ in their fractions."""
    gs = GearSet(sun_teeth=80, planet_teeth=30, ring_teeth=140, n_planets=4)
    assert coincidence_notes(MemberOrders.of(gs)) == []


@pytest.mark.parametrize(("shares", "verdict"), [
    ((0.6, 0.15, 0.15, 0.1), "planet"),     # one window stands out: a planet
    ((0.27, 0.25, 0.25, 0.23), "sun"),      # every window alike: the sun meshes with all
    ((0.35, 0.31, 0.2, 0.14), None)])       # neither: left ambiguous
def test_coinciding_sun_and_planet_are_told_apart_by_where_the_modulation_lives(
        shares: tuple[float, ...], verdict: str | None) -> None:
    """A planet run-out lives in one planet's window, a sun run-out in all of them."""
    env = EnvelopeAnalysis(shares, 0.0)
    assert decide_by_localisation(["sun", "planet"], env, planet_known=True) == verdict


def test_without_a_tachometer_coinciding_families_stay_ambiguous() -> None:
    """No planet positions, no localisation."""
    env = EnvelopeAnalysis((0.7, 0.1, 0.1, 0.1), 0.0)
    assert decide_by_localisation(["sun", "planet"], env, planet_known=False) is None


def family(member: str, p_noise: float = 1e-6) -> FamilyEvidence:
    line = LineReading(Candidate(144.667, member, 1, 1, "H_m + H_p/c"), 0.01, 30.0)
    return FamilyEvidence(member, 14 / 3, (line,), True, p_noise, 1e-4, True, (line,), True)


def test_the_confidence_is_shared_and_the_planet_named_only_when_known() -> None:
    """A family attributed to one of two coinciding members carries half the confidence; the
    planet is named from the window shares only when the planets' positions are known."""
    env = EnvelopeAnalysis((0.6, 0.15, 0.15, 0.1), 0.05)
    known = attribution_from(family("planet"), env, 1.0, planet_known=True)
    assert known.planet == 1 and known.confidence == pytest.approx(1.0, abs=1e-5)
    assert known.modulation == "am" and known.evidence[0].snr_db == 30.0
    shared = attribution_from(family("planet"), env, 0.5, planet_known=False, source="sun")
    assert shared.source == "sun" and shared.planet is None
    assert shared.confidence == pytest.approx(0.5, abs=1e-5)


def _energy_family(member: str = "planet") -> FamilyEvidence:
    """A family detected by its summed power alone: four first-order lines at 9 dB, none
    significant (10 dB), whose summed power is improbable under noise."""
    lines = tuple(LineReading(Candidate(140.3 + k, member, 1, 1, f"H_m + H_p/c + {k}"), 0.01, 9.0)
                  for k in range(4))
    summed = SummedPower(lines, 10 * math.log10(4 * 10**0.9), 1e-6)
    return FamilyEvidence(member, 14 / 3, lines, True, 1e-6, 1e-4, True, (), True,
                          rule="summed power", detecting=lines, summed=summed)


def test_an_energy_detection_carries_its_summed_power_as_evidence() -> None:
    """No line is significant, so the evidence is the figure that detected the family: the summed
    power of its strongest first-order lines, with its own noise probability, then the lines."""
    env = EnvelopeAnalysis((0.25, 0.25, 0.25, 0.25), 0.0)
    a = attribution_from(_energy_family(), env, 1.0, planet_known=True)
    assert a.evidence[0].kind == "summed-power" and a.evidence[0].lines == 4
    assert a.evidence[0].snr_db == pytest.approx(15.02, abs=0.01)
    assert a.evidence[0].p_noise == pytest.approx(1e-6)
    assert [e.kind for e in a.evidence[1:]] == ["line"] * 4


def test_a_detection_without_evidence_is_no_attribution() -> None:
    """A family flagged detected but with no line and no summed power to show (nothing a user
    could check) is not attributed."""
    orders = MemberOrders.of(GearSet(sun_teeth=80, planet_teeth=30, ring_teeth=140, n_planets=4))
    empty = FamilyEvidence("planet", 14 / 3, (), True, 1e-6, 0.0, True, (), True)
    quiet = {m: FamilyEvidence(m, h, (), False, 1.0, 0.0, m != "ring")
             for m, h in orders.members.items()}
    analysis = FamilyAnalysis({**quiet, "planet": empty}, None, orders)
    result = attribute_families(analysis, lambda f: EnvelopeAnalysis(None, 0.0), False)
    assert result.attributions == ()


@pytest.mark.filterwarnings("ignore::diagnostics.kinematics.GeometryWarning")
def test_coinciding_families_without_a_tachometer_are_a_split_not_a_half_confidence() -> None:
    """Z_s = Z_p: the lines could be the sun's or the planet's. Each attribution keeps the
    family's detection probability and names the other member; the split is not a 50 %."""
    gs = GearSet(sun_teeth=31, planet_teeth=31, ring_teeth=89, n_planets=4)
    orders = MemberOrders.of(gs)
    fams = {m: family(m) if m != "ring" else FamilyEvidence(m, 1.0, (), False, 1.0, 0.0, False)
            for m in orders.members}
    fams = {m: f if m == "ring" else FamilyEvidence(m, orders.members[m], f.readings, True,
                                                    1e-6, 1e-4, True, f.significant, True,
                                                    rule="strong line")
            for m, f in fams.items()}
    result = attribute_families(FamilyAnalysis(fams, None, orders),
                                lambda f: EnvelopeAnalysis(None, 0.0), False)
    by = {a.source: a for a in result.attributions}
    assert set(by) == {"sun", "planet"}
    assert by["sun"].coincides_with == ("planet",) and by["planet"].coincides_with == ("sun",)
    assert all(a.confidence == pytest.approx(1.0, abs=1e-5) for a in by.values())


def test_a_member_whose_family_is_on_the_grid_is_unjudged() -> None:
    """42/14/70, ring fixed: H_p/c = 70/14 = 5, a whole order, so every planet line is on the
    healthy grid and a planet run-out shows nothing of its own: the planet is listed as unjudged
    (the held ring is the baseline stage's to report), the sun (H_s/c = 5/3) is judged."""
    gs = GearSet(sun_teeth=42, planet_teeth=14, ring_teeth=70, n_planets=4)
    orders = MemberOrders.of(gs)
    fams = {m: FamilyEvidence(m, h, (), False, 1.0, 0.0, m == "sun")
            for m, h in orders.members.items()}
    unjudged = unjudged_members(FamilyAnalysis(fams, None, orders))
    assert [m for m, _ in unjudged] == ["planet"]
    assert "whole order" in unjudged[0][1]
