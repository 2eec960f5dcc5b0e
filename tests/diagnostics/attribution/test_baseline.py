"""The held member against a baseline record: changed grid lines, or 'cannot be judged'."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from diagnostics.attribution.baseline import baseline_change, fit_common_gain, judge_held_members
from diagnostics.attribution.families import MemberOrders, family_evidence
from diagnostics.kinematics import GearSet
from diagnostics.orders.order_tracking import AngleSignal

#: 80/30/140, ring fixed: H_r/c = 1, so a ring run-out only changes the grid lines H_m + k.
PAPER = GearSet(sun_teeth=80, planet_teeth=30, ring_teeth=140, n_planets=4, fixed="ring")
ORDERS = MemberOrders.of(PAPER)
REVS, SPR = 24, 1024


def record(ring_runout: float, seed: int) -> AngleSignal:
    """The in-phase set's mesh line through the four windows (1/2 - cos(8 pi theta)/2), its
    amplitude modulated once per carrier revolution by ``ring_runout``, plus noise 1e-4."""
    theta = np.arange(REVS * SPR) / SPR
    windows = 0.5 - 0.5 * np.cos(2 * math.pi * 4 * theta)
    x = windows * (1 + ring_runout * np.cos(2 * math.pi * theta)) * np.cos(2 * math.pi * 140 * theta)
    x += 1e-4 * np.random.default_rng(seed).normal(size=x.size)
    return AngleSignal(x, SPR, 0.0, SPR / 2.0, (10.0, 10.0), False, "tachometer")


def analysis(ring_runout: float, seed: int):
    return family_evidence(record(ring_runout, seed), ORDERS)


def test_the_ring_is_held_and_not_judgeable_on_its_own() -> None:
    """With the ring fixed H_r/c = 1: its family is the healthy grid itself."""
    assert ORDERS.held == ("ring",) and "ring" not in ORDERS.judgeable


def test_a_held_ring_runout_changes_the_grid_lines_next_to_the_mesh_line() -> None:
    """A 2 % once-per-revolution AM puts 1 % of the mesh line at H_m +/- 1 (and their
    planet-pass copies): far above both the 0.2 % floor and the noise."""
    change = baseline_change(analysis(0.02, 1), analysis(0.0, 2), "ring")
    assert change.changed
    assert {139.0, 141.0} <= {e.order for e in change.lines}
    assert change.lines_compared == 4 * PAPER.n_planets + 5      # H_m + k, |k| <= 2N + 2


def test_two_healthy_records_differ_by_noise_only() -> None:
    """Two healthy records of one gearbox: no line moves by 4.5 sigma."""
    change = baseline_change(analysis(0.0, 1), analysis(0.0, 2), "ring")
    assert not change.changed and change.relative_change < 1e-3


def test_a_changed_ring_is_attributed_against_the_baseline() -> None:
    """The held member's attribution comes from the baseline comparison, AM, with the chance
    that noise made its strongest change among the lines compared taken off its confidence."""
    judged = judge_held_members(analysis(0.02, 1), analysis(0.0, 2))
    assert [(a.source, a.method, a.modulation) for a in judged.attributions] == [
        ("ring", "baseline-change", "am")]
    assert judged.attributions[0].confidence == pytest.approx(1.0)
    assert judged.ambiguities == ()


def test_without_a_baseline_the_held_member_cannot_be_judged() -> None:
    """No line moves to a new order: the report says so rather than guess."""
    judged = judge_held_members(analysis(0.02, 1), None)
    assert judged.attributions == ()
    assert judged.ambiguities == (
        "a run-out of the ring (the held member) moves no line to a new order (H_r/c = 1): it "
        "cannot be judged without a baseline record of the same gearbox",)


# --- the common gain and slope taken out (fit_common_gain) -----------------------------------
#: 21 grid lines H_m + k, |k| <= 10, of H_m = 140: offsets u_k = k / H_m.
OFFSETS = np.arange(-10, 11) / 140.0


def synthetic_lines(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=OFFSETS.size) + 1j * rng.normal(size=OFFSETS.size)


def test_the_fit_recovers_a_complex_gain_and_a_slope_exactly() -> None:
    """Noise-free lines a = g (1 + s u) b: g (with its phase) and s come back to rounding, and
    nothing is left to judge."""
    b = synthetic_lines(3)
    g, s = 0.87 * np.exp(0.4j), 0.9
    fit = fit_common_gain(g * (1 + s * OFFSETS) * b, b, OFFSETS, 1e-6, 1e-6)
    assert fit.gain == pytest.approx(g, abs=1e-12) and fit.slope == pytest.approx(s, abs=1e-12)
    assert np.max(np.abs(fit.residual)) < 1e-12 and np.max(fit.z) < 1e-3


def test_the_fit_recovers_a_real_gain_of_magnitudes() -> None:
    """Without phases the gain is real: |a| = g (1 + s u) |b|."""
    b = np.abs(synthetic_lines(4))
    fit = fit_common_gain(1.12 * (1 - 0.6 * OFFSETS) * b, b, OFFSETS, 1e-6, 1e-6)
    assert fit.gain == pytest.approx(1.12, abs=1e-12) and fit.slope == pytest.approx(-0.6, abs=1e-12)


def test_a_new_line_is_left_whole_in_the_residual() -> None:
    """A change where the baseline has no line (a held run-out's H_m +/- 1 of an in-phase set)
    is nothing the gain or slope can make: the residual there is the change itself."""
    b = synthetic_lines(5)
    b[11] = 0.0
    a = 1.05 * np.exp(-0.2j) * (1 + 0.3 * OFFSETS) * b
    a[11] = 0.01 + 0.02j
    fit = fit_common_gain(a, b, OFFSETS, 1e-4, 1e-4)
    assert fit.residual[11] == pytest.approx(0.01 + 0.02j, abs=1e-12)
    assert np.delete(np.abs(fit.residual), 11).max() < 1e-12
    # No leverage there (the model is 0 at that line): the line's own noise judges it.
    sigma = math.hypot(1e-4, 1e-4 * 1.05 * (1 + 0.3 * OFFSETS[11]))
    assert fit.z[11] == pytest.approx(abs(0.01 + 0.02j) / sigma, rel=1e-9)


def test_a_phase_slope_is_a_change_of_shape_not_of_gain() -> None:
    """A phase that grows across the lines (the odd part of a held member's modulation across
    each planet's pass) is not a real slope: it stays in the residual, line for line."""
    b = np.abs(synthetic_lines(6)) * (1 + 0j)
    b = (b + b[::-1]) / 2                          # |b| symmetric about H_m: the change is odd
    change = 1j * 0.05 * OFFSETS * b
    fit = fit_common_gain(0.95 * (b + change), b, OFFSETS, 1e-6, 1e-6)
    np.testing.assert_allclose(fit.residual, 0.95 * change, atol=1e-12)
    assert abs(fit.gain - 0.95) < 1e-12


@pytest.mark.parametrize("magnitudes", [False, True])
def test_noise_alone_keeps_the_designed_false_alarm_rate(magnitudes: bool) -> None:
    """Both records noisy, the gain and slope fitted: the residual has fewer degrees of freedom,
    and each line's statistic still has the tail of one line of noise. Complex: z^2 ~ Exp(1)
    (mean 1; P(z^2 > 3) = exp(-3)); magnitudes: one real part, P(z > x) = erfc(x). Judged on
    the raw noise instead, the mean would be (42 - 3) / 42 of it."""
    rng = np.random.default_rng(7)
    noise_a, noise_b, zs = 0.01, 0.02, []

    def complex_noise(scale: float) -> np.ndarray:
        """Complex Gaussian noise of E|e|^2 = scale^2 on every line."""
        return scale / math.sqrt(2) * (rng.normal(size=OFFSETS.size)
                                       + 1j * rng.normal(size=OFFSETS.size))

    for _ in range(1500):
        truth = 0.3 * synthetic_lines(int(rng.integers(1 << 30)))
        a = 0.9 * np.exp(0.3j) * (1 + 0.7 * OFFSETS) * truth + complex_noise(noise_a)
        b = truth + complex_noise(noise_b)
        if magnitudes:
            truth = np.abs(truth) + 0.1
            a = 0.9 * (1 + 0.7 * OFFSETS) * truth + complex_noise(noise_a).real
            b = truth + complex_noise(noise_b).real
        zs.append(fit_common_gain(a, b, OFFSETS, noise_a, noise_b).z)
    z2 = np.concatenate(zs) ** 2
    if magnitudes:
        assert np.mean(z2) == pytest.approx(0.5, rel=0.04)
        assert np.mean(z2 > 3.0) == pytest.approx(math.erfc(math.sqrt(3.0)), rel=0.15)
    else:
        assert np.mean(z2) == pytest.approx(1.0, rel=0.03)
        assert np.mean(z2 > 3.0) == pytest.approx(math.exp(-3.0), rel=0.08)


def louder_record(gain: float) -> AngleSignal:
    healthy = record(0.0, 1)
    return dataclasses.replace(healthy, signal=gain * healthy.signal)


def test_a_louder_healthy_record_is_no_change_and_says_how_much() -> None:
    """The same gearbox 8 % louder (another load, a remounted sensor): the gain is taken out,
    reported, and nothing is attributed."""
    louder = family_evidence(louder_record(1.08), ORDERS)
    judged = judge_held_members(louder, analysis(0.0, 2), speed_ratio=1.0)
    assert judged.attributions == ()
    assert judged.comparison.gain_ratio == pytest.approx(1.08, abs=1e-3)
    assert judged.comparison.changed_lines == 0 and judged.comparison.lines_compared == 21
    assert judged.warnings == ()                  # 8 % is within baseline_gain_note
    quieter = family_evidence(louder_record(0.85), ORDERS)
    notes = judge_held_members(quieter, analysis(0.0, 2)).warnings
    assert notes == ("the record is 15.0 % quieter than its baseline: another load or a remounted "
                     "sensor; taken out before the held member is judged",)
