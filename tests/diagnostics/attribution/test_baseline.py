"""The held member against a baseline record: changed grid lines, or 'cannot be judged'."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from diagnostics.attribution.baseline import (
    MAGNITUDES_ONLY,
    OFFSET_UNKNOWN,
    baseline_change,
    exp_equivalent,
    fit_common_gain,
    judge_held_members,
)
from diagnostics.attribution.families import MemberOrders, family_evidence
from diagnostics.attribution.line_statistics import best_top_sum
from diagnostics.kinematics import GearSet
from diagnostics.orders.order_tracking import AngleSignal

#: 80/30/140, ring fixed: H_r/c = 1, so a ring run-out only changes the grid lines H_m + k.
PAPER = GearSet(sun_teeth=80, planet_teeth=30, ring_teeth=140, n_planets=4, fixed="ring")
ORDERS = MemberOrders.of(PAPER)
REVS, SPR = 24, 1024


def record(ring_runout: float, seed: int, noise: float = 1e-4) -> AngleSignal:
    """The in-phase set's mesh line through the four windows (1/2 - cos(8 pi theta)/2), its
    amplitude modulated once per carrier revolution by ``ring_runout``, plus white noise of
    standard deviation ``noise`` per sample."""
    theta = np.arange(REVS * SPR) / SPR
    windows = 0.5 - 0.5 * np.cos(2 * math.pi * 4 * theta)
    x = windows * (1 + ring_runout * np.cos(2 * math.pi * theta)) * np.cos(2 * math.pi * 140 * theta)
    x += noise * np.random.default_rng(seed).normal(size=x.size)
    return AngleSignal(x, SPR, 0.0, SPR / 2.0, (10.0, 10.0), False, "tachometer")


def analysis(ring_runout: float, seed: int, noise: float = 1e-4):
    return family_evidence(record(ring_runout, seed, noise), ORDERS)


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
    # The raw score is unsaturated: H_m +/- 1 stand about 1e-2 / 4 over a line noise of 1.8e-6,
    # z^2 ~ 2e6, so log10 p is of order -1e6, where the confidence is 1 to the last bit.
    assert judged.attributions[0].score_log10_p_noise < -1e5


#: Each of the changed lines of a 0.3 % AM under noise 1e-2 (line noise 1.8e-4 for the two
#: records): H_m +/- 1 at 7.5e-4 (z ~ 4), H_m +/- 3, +/- 5 at 3.8e-4 (z ~ 2); the floor is
#: 1.25e-4 (2.5e-4 of the mesh line 0.5).
SPREAD_RUNOUT, SPREAD_NOISE = 0.003, 1e-2


@pytest.mark.parametrize("seed", range(4))
def test_a_change_spread_over_lines_is_found_by_its_summed_power(seed: int) -> None:
    """No line reaches z = 4.5 (so the two-line rule finds nothing), but the summed power of the
    strongest few is improbable under noise: the energy detector reports the run-out, its
    summed change first in the evidence, with the noise probability of the top-K sum."""
    change = baseline_change(analysis(SPREAD_RUNOUT, 10 + seed, SPREAD_NOISE),
                             analysis(0.0, 50 + seed, SPREAD_NOISE), "ring")
    assert change.changed and change.rule == "summed change" and change.changed_lines < 2
    summed, *lines = change.lines
    assert summed.kind == "summed-power" and summed.p_noise <= 1e-4
    assert {139.0, 141.0} <= {e.order for e in lines[:summed.lines]}
    assert change.log10_p_noise == pytest.approx(math.log10(change.p_noise), abs=1e-3)
    healthy = baseline_change(analysis(0.0, 10 + seed, SPREAD_NOISE),
                              analysis(0.0, 50 + seed, SPREAD_NOISE), "ring")
    assert not healthy.changed


@pytest.mark.slow
@pytest.mark.parametrize("magnitudes", [False, True])
def test_the_summed_change_keeps_its_false_alarm_rate_under_noise(magnitudes: bool) -> None:
    """Noise alone, gain and slope fitted: the energy detector's p-value (the top-K sum of the
    residuals' Exp(1)-equivalent powers against K of 21 independent Exp(1), Bonferroni over the
    K) falls under 1 % in at most 1 % of the draws. The residuals share the fit (three real
    parameters of 42) and the null ignores that: their dependence only thins the tail, and the
    Bonferroni factor over the K is conservative too (about 0.75 % here)."""
    rng = np.random.default_rng(11)
    p = []
    for _ in range(3000):
        truth = 0.3 * (rng.normal(size=OFFSETS.size) + 1j * rng.normal(size=OFFSETS.size))
        ea, eb = (s / math.sqrt(2) * (rng.normal(size=OFFSETS.size)
                                      + 1j * rng.normal(size=OFFSETS.size)) for s in (0.01, 0.02))
        a, b = 0.9 * np.exp(0.3j) * (1 + 0.7 * OFFSETS) * truth + ea, truth + eb
        if magnitudes:
            truth = np.abs(truth) + 0.1
            a, b = 0.9 * (1 + 0.7 * OFFSETS) * truth + ea.real, truth + eb.real
        fit = fit_common_gain(a, b, OFFSETS, 0.01, 0.02)
        p.append(best_top_sum(exp_equivalent(fit.z, not magnitudes), (2, 4, 8)).p_noise)
    assert 0.0035 <= np.mean(np.array(p) <= 0.01) <= 0.012


def test_magnitudes_map_to_the_exponential_tail() -> None:
    """On magnitudes P(z_k > z) = erfc(z): its Exp(1) equivalent is -ln erfc(z), finite far out
    (z = 30: erfc underflows nowhere near, 900 + ln(30 sqrt(pi)))."""
    z = np.array([0.0, 1.0, 3.0, 30.0])
    y = exp_equivalent(z, complex_gain=False)
    np.testing.assert_allclose(y[:3], -np.log([math.erfc(v) for v in z[:3]]), rtol=1e-12)
    assert y[3] == pytest.approx(900 + math.log(30 * math.sqrt(math.pi)), rel=1e-6)
    np.testing.assert_allclose(exp_equivalent(z, complex_gain=True), z ** 2)


def test_without_phases_an_unchanged_held_member_is_unjudged() -> None:
    """Magnitudes only (no carrier tachometer on both records) and nothing changed: the held
    member is not called healthy, it is listed as unjudged with the reason; a change the
    magnitudes do show (a 2 % AM) is still attributed."""
    quiet = judge_held_members(analysis(0.0, 1), analysis(0.0, 2), use_phase=False)
    assert quiet.attributions == () and quiet.unjudged == (("ring", MAGNITUDES_ONLY),)
    assert quiet.comparison is not None and not quiet.comparison.phase_compared
    loud = judge_held_members(analysis(0.02, 1), analysis(0.0, 2), use_phase=False)
    assert [a.source for a in loud.attributions] == ["ring"] and loud.unjudged == ()
    assert judge_held_members(analysis(0.0, 1), analysis(0.0, 2)).unjudged == ()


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


def test_the_slope_prior_keeps_a_shape_change_the_free_slope_takes() -> None:
    """A change of magnitude that grows evenly across the band (a shape change the free slope
    fits whole) stays in the residual once the slope's prior scale is far under it: the ridge
    solution is s = s_true / (1 + 1 / (2 sigma_s^2 sum u^2 |b|^2 / Sigma)), near 0 here."""
    b = synthetic_lines(7)
    a = (1 + 0.5 * OFFSETS) * b
    free = fit_common_gain(a, b, OFFSETS, 1e-4, 1e-4)
    assert free.slope == pytest.approx(0.5, abs=1e-9) and np.max(free.z) < 1e-3
    held = fit_common_gain(a, b, OFFSETS, 1e-4, 1e-4, slope_scale=1e-6)
    assert abs(held.slope) < 1e-3 and np.max(held.z) > 100.0


def test_the_fit_recovers_a_carrier_angle_offset_in_each_band() -> None:
    """Two bands (harmonics 1 and 2 of H_m = 140) with their own gains and slopes and one
    carrier-angle offset delta, line l H_m + k turned by k delta: all come back exactly, from any
    offset over the turn (the fit starts on a grid of offsets)."""
    b = np.concatenate([synthetic_lines(8), synthetic_lines(9)])
    k = np.tile(np.arange(-10, 11), 2).astype(float)
    band = np.repeat([0, 1], 21)
    u = k / np.where(band == 0, 140.0, 280.0)
    g = np.where(band == 0, 0.9 * np.exp(0.3j), 1.2 * np.exp(-1.1j))
    s = np.where(band == 0, 0.4, -0.7)
    for delta in (2.5, -0.04):
        a = g * np.exp(1j * k * delta) * (1 + s * u) * b
        fit = fit_common_gain(a, b, u, 1e-6, 1e-6, band=band, shifts=k)
        assert fit.offset_rad == pytest.approx(delta, abs=1e-9)
        assert fit.slopes == pytest.approx((0.4, -0.7), abs=1e-9)
        assert np.max(np.abs(fit.residual)) < 1e-9


def test_phases_up_to_an_offset_leave_an_unchanged_held_member_unjudged() -> None:
    """On a common shaft angle without a carrier-locked pulse an unchanged held member is
    unjudged, with the offset's reason."""
    quiet = judge_held_members(analysis(0.0, 1), analysis(0.0, 2), use_phase=False,
                               common_angle=True)
    assert quiet.attributions == () and quiet.unjudged == (("ring", OFFSET_UNKNOWN),)
    assert quiet.comparison is not None and quiet.comparison.phase_compared
