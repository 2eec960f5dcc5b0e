"""Sideband families: candidate lines off the healthy grid, coincidences and detection."""

from __future__ import annotations

import numpy as np

from diagnostics.attribution.families import (
    Candidate,
    LineReading,
    MemberOrders,
    candidate_lines,
    coinciding,
    detection,
    energy_p_value,
    family_evidence,
)
from diagnostics.kinematics import GearSet
from diagnostics.orders.order_tracking import AngleSignal


def test_candidates_avoid_the_healthy_grid() -> None:
    """With the ring fixed H_r/c = 1: every ring line l H_m +/- n + k is a whole order, so the
    ring has no candidate at all, while the planet has many."""
    cands = candidate_lines(140.0, {"ring": 1.0, "planet": 14 / 3}, [1], 10, 1.0, 0.01, 500.0)
    assert cands["ring"] == []
    assert cands["planet"] and all(abs(c.order - round(c.order)) > 0.3 for c in cands["planet"])


def test_equal_fractional_orders_coincide() -> None:
    """Z_s = Z_p (or mirrored fractions) makes two families indistinguishable."""
    assert coinciding({"sun": 2.871, "planet": 2.871}, "sun", "planet")
    assert coinciding({"sun": 1.25, "planet": 4.75}, "sun", "planet")
    assert not coinciding({"sun": 1.75, "planet": 14 / 3}, "sun", "planet")


def _family(snr_db: list[float]) -> list[LineReading]:
    """First-order readings of one family with the given line SNRs."""
    return [LineReading(Candidate(140.0 + 0.3 + k, "planet", 1, 1, f"line {k}"), 1.0, v)
            for k, v in enumerate(snr_db)]


def test_spread_family_is_detected_by_its_summed_power() -> None:
    """A family whose energy is spread over planet-pass lines (12.5, 10.8 and four at 7.9 dB,
    among 60 tested): no single line reaches 13 dB, only one 11 dB and only two 8 dB, so every
    line-count rule misses it; their summed power has a noise probability near 1e-10 and the
    energy detector finds it."""
    rng = np.random.default_rng(3)
    noise_db = list(10.0 * np.log10(rng.exponential(size=54)))
    readings = _family([12.5, 10.8, 7.9, 7.9, 7.9, 7.9] + noise_db)
    assert energy_p_value(readings) < 1e-9
    assert detection(readings)
    # Weaker lines are not enough (p ~ 2.7e-4 against the 1e-4 per family allowed).
    assert not detection(_family([10.5, 7.9, 7.9] + noise_db))


def test_noise_only_family_is_not_detected() -> None:
    """Sixty lines of pure noise (z^2 ~ Exp(1)): 200 families, none detected (the designed
    false-alarm probability per family is about 1e-4, so a false alarm among 200 has a chance of
    about 2 %: this seed has none, and a detector far looser than designed would show one)."""
    rng = np.random.default_rng(11)
    for _ in range(200):
        readings = _family(list(10.0 * np.log10(rng.exponential(size=60))))
        assert not detection(readings)


def _angle_signal(lines: dict[float, float], revolutions: int, noise_rms: float = 0.01,
                  samples_per_rev: int = 512, seed: int = 0) -> AngleSignal:
    """A carrier-angle record of whole revolutions: cosines of the given amplitudes at the given
    orders, plus white noise (the angle-domain record the family fit reads)."""
    theta = np.arange(revolutions * samples_per_rev) / samples_per_rev
    x = sum(a * np.cos(2 * np.pi * o * theta) for o, a in lines.items())
    x = x + np.random.default_rng(seed).normal(0.0, noise_rms, theta.size)
    return AngleSignal(x, samples_per_rev, 0.0, 0.4 * samples_per_rev, (10.0, 10.0), True,
                       "tachometer")


PAPER_SET = GearSet(sun_teeth=80, planet_teeth=30, ring_teeth=140, n_planets=4)


def test_a_line_within_the_window_main_lobe_detects_the_planet() -> None:
    """80/30/140 N = 4: H_p/c = 14/3. A line at H_m + H_p/c + 1 (window shift k = 1, inside the
    main lobe |k| < 2N of the planet-pass window) 30 dB over the noise is a planet family."""
    orders = MemberOrders.of(PAPER_SET)
    signal = _angle_signal({140.0: 1.0, 140 + 14 / 3 + 1: 0.02}, 40)
    planet = family_evidence(signal, orders).families["planet"]
    assert planet.detected and planet.rule == "strong line"


def test_a_line_beyond_the_window_main_lobe_is_no_evidence() -> None:
    """The same line moved to k = 11 (> 2N = 8): the Hann window of width 2 pi/N puts 30 dB less
    there than at the family's centre, so a line there with nothing at the centre is not a
    run-out's: it is fitted (its reading is kept, marked implausible) but detects nothing."""
    orders = MemberOrders.of(PAPER_SET)
    order = 140 + 14 / 3 + 11
    signal = _angle_signal({140.0: 1.0, order: 0.02}, 40)
    planet = family_evidence(signal, orders).families["planet"]
    reading = min(planet.readings, key=lambda r: abs(r.candidate.order - order))
    assert abs(reading.candidate.order - order) < 1e-6 and reading.snr_db > 25
    assert not reading.plausible
    assert not planet.detected and planet.significant == ()


def test_sidebands_without_their_mesh_line_are_no_evidence() -> None:
    """The k = 1 line of the first test with no mesh line at all (no grid line within N orders
    of H_m stands out): there is no mesh to modulate, so the line is no sideband evidence."""
    orders = MemberOrders.of(PAPER_SET)
    analysis = family_evidence(_angle_signal({140 + 14 / 3 + 1: 0.02}, 40), orders)
    assert analysis.fit.mesh_present == {1: False}
    assert not analysis.families["planet"].detected


def test_two_candidates_in_one_resolution_bin_are_read_once() -> None:
    """43/32/107 N = 3 over 20 revolutions (bins of 0.05 order): H_m + H_p/c - 4 = 106.344 and
    H_m - 2 H_p/c + 6 = 106.3125 are 0.031 order apart, one line of this record. The family
    holds one reading of that column, labelled by its first-order candidate, so a noise peak
    there cannot count as two lines."""
    gs = GearSet(sun_teeth=43, planet_teeth=32, ring_teeth=107, n_planets=3)
    orders = MemberOrders.of(gs)
    h = 107 / 32
    planet = family_evidence(_angle_signal({107.0: 1.0}, 20), orders).families["planet"]
    columns = [r.column for r in planet.readings]
    assert len(columns) == len(set(columns))
    near = [r for r in planet.readings if abs(r.candidate.order - (107 + h - 4)) < 0.05]
    assert len(near) == 1 and near[0].candidate.n == 1


def test_short_record_noise_passes_the_detector_at_the_designed_rate() -> None:
    """Families of 60 noise-only lines whose floors are estimated from 12 bins each (a 20-25
    revolution record): measured ratios are F(2, 24), whose tail at 11 dB is 60 times exp(-12.6).
    Read as known-noise SNRs, 1 % of 500 such families pass the detector (5 with this seed; the
    design is ~1e-4 per family); read with their degrees of freedom, none does."""
    rng = np.random.default_rng(21)
    naive = fair = 0
    for _ in range(500):
        x = rng.exponential(size=60) / rng.exponential(size=(60, 12)).mean(axis=1)
        snr = list(10.0 * np.log10(x))
        naive += detection(_family(snr))
        fair += detection([LineReading(Candidate(140.3 + k, "planet", 1, 1, f"line {k}"), 1.0, v,
                                       noise_dof=12.0) for k, v in enumerate(snr)])
    assert naive >= 3
    assert fair == 0


def test_a_weaker_family_is_judged_against_the_stronger_detected_ones() -> None:
    """``explained_families``: the strongest detected family keeps its readings; a weaker one is
    judged again with the stronger ones explaining (and names the first when it no longer
    stands out); an undetected family is not made detected."""
    from dataclasses import replace as _replace

    from diagnostics.attribution.families import FamilyEvidence, explained_families

    def fam(member: str, detected: bool, energy: float) -> FamilyEvidence:
        return FamilyEvidence(member, 1.0, (), detected, 1e-9 if detected else 1.0, energy, True)

    families = {"sun": fam("sun", True, 1e-8), "ring": fam("ring", False, 0.0),
                "planet": fam("planet", True, 1e-2)}
    seen: list[tuple[str, tuple[str, ...]]] = []

    def rejudge(member, explaining):
        seen.append((member, tuple(f.member for f in explaining)))
        return _replace(families[member], detected=False)

    out = explained_families(families, rejudge)
    assert list(out) == ["sun", "ring", "planet"]
    assert out["planet"].detected and out["planet"].explained_by_family is None
    assert not out["sun"].detected and out["sun"].detected_locally
    assert out["sun"].explained_by_family == "planet"
    assert not out["ring"].detected and out["ring"].explained_by_family is None
    assert seen == [("sun", ("planet",)), ("ring", ("planet",))]
