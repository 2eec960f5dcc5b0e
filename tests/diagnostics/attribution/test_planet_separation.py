"""Planet separation: which planet's window holds a family, and whether it is AM or FM."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from diagnostics.attribution.families import MemberOrders, family_evidence
from diagnostics.attribution.planet_separation import (
    PlanetView,
    envelope_analysis,
    modulation_kind,
    named_planet,
)
from diagnostics.kinematics import GearSet
from diagnostics.orders.order_tracking import AngleSignal
from diagnostics.planet_pass import planet_pass_windows

#: The paper's 80/30/140, four planets in phase, ring fixed: H_m = 140, H_p/c = 14/3.
PAPER = GearSet(sun_teeth=80, planet_teeth=30, ring_teeth=140, n_planets=4, fixed="ring")
REVS, SPR = 24, 1024


def planet_record(planet: int, am: float = 0.0, fm: float = 0.0, noise: float = 1e-4,
                  seed: int = 0) -> AngleSignal:
    """Four planets' mesh lines cos(2 pi H_m theta) seen through their windows; planet ``planet``
    alone modulated once per planet revolution relative to the carrier (H_p/c), in amplitude by
    ``am`` or in phase by ``fm`` rad; white noise of RMS ``noise``."""
    theta = np.arange(REVS * SPR) / SPR
    windows = planet_pass_windows(theta, 1.0, PAPER.planet_angles_rad)
    h_p = PAPER.orders().planet
    x = np.zeros(theta.size)
    for i, w in enumerate(windows):
        mod = np.cos(2 * math.pi * h_p * theta) if i + 1 == planet else 0.0
        x += w * (1.0 + am * mod) * np.cos(2 * math.pi * 140.0 * theta + fm * mod)
    x += noise * np.random.default_rng(seed).normal(size=x.size)
    return AngleSignal(x, SPR, 0.0, SPR / 2.0, (10.0, 10.0), False, "tachometer")


def envelope(signal: AngleSignal):
    analysis = family_evidence(signal, MemberOrders.of(PAPER))
    family = analysis.families["planet"]
    assert family.detected
    return envelope_analysis(family, analysis, signal, PlanetView(PAPER.planet_angles_rad))


@pytest.mark.parametrize("planet", [1, 3])
def test_an_amplitude_modulated_planet_is_found_in_its_window_and_called_am(planet: int) -> None:
    """A planet run-out lives in its own planet's window (McFadden 1991): that window holds the
    largest share of the family, and the envelope, projected on the healthy one, is real."""
    env = envelope(planet_record(planet, am=0.05))
    assert named_planet(env.planet_shares) == planet
    assert sum(env.planet_shares) == pytest.approx(1.0)
    assert modulation_kind(env.fm_fraction) == "am"


def test_a_phase_modulated_planet_is_called_fm() -> None:
    """FM of a small index m puts i m/2 of the line in each sideband: the projection on the
    healthy envelope is imaginary."""
    env = envelope(planet_record(2, fm=0.05))
    assert named_planet(env.planet_shares) == 2
    assert modulation_kind(env.fm_fraction) == "fm"


def test_a_family_detected_without_a_significant_line_still_names_its_planet() -> None:
    """The faint-lines and summed-power rules detect a family whose lines are each below the
    significance level (a short record's planet-pass spread family): the lines the detection
    rested on carry the envelope, so the planet's window is still weighed and named."""
    signal = planet_record(3, am=0.05)
    analysis = family_evidence(signal, MemberOrders.of(PAPER))
    family = dataclasses.replace(analysis.families["planet"], significant=())
    assert family.detecting
    env = envelope_analysis(family, analysis, signal, PlanetView(PAPER.planet_angles_rad))
    assert named_planet(env.planet_shares) == 3


def test_without_the_planets_positions_no_shares_are_given() -> None:
    """A declared speed gives no carrier angle origin: the envelope is judged over the whole
    record and no planet shares are reported."""
    signal = planet_record(1, am=0.05)
    analysis = family_evidence(signal, MemberOrders.of(PAPER))
    env = envelope_analysis(analysis.families["planet"], analysis, signal, None)
    assert env.planet_shares is None and modulation_kind(env.fm_fraction) == "am"


@pytest.mark.parametrize(("shares", "planet"), [
    ((0.5, 0.2, 0.15, 0.15), 1), ((0.1, 0.2, 0.45, 0.25), 3),
    ((0.3, 0.28, 0.22, 0.2), None), (None, None)])
def test_a_planet_is_named_only_when_it_stands_out_from_every_other(shares, planet) -> None:
    """The faulty planet's window must hold 1.2 times the runner-up's energy: the dynamics
    spread its modulation over its neighbours, so an even split is not the reference."""
    assert named_planet(shares) == planet


@pytest.mark.parametrize(("fraction", "kind"), [(0.01, "am"), (0.5, "am+fm"), (0.95, "fm")])
def test_modulation_kind_follows_the_fm_fraction(fraction: float, kind: str) -> None:
    """A real envelope is AM, an imaginary one FM, a mix of both am+fm."""
    assert modulation_kind(fraction) == kind
