"""The mesh lines a declared set must show (McFadden-Smith, the planet-pass window's Fourier
coefficients) and their check on order-tracked records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics.kinematics import GearSet
from diagnostics.orders.mesh_lines import (
    check_mesh_lines,
    expected_mesh_lines,
    window_coefficient,
)
from diagnostics.orders.order_tracking import AngleSignal


def _set(zs: int, zp: int, zr: int, n: int, fixed: str = "ring") -> GearSet:
    return GearSet(sun_teeth=zs, planet_teeth=zp, ring_teeth=zr, n_planets=n, fixed=fixed)


def test_sequentially_phased_set_shows_lines_beside_the_mesh_order_not_at_it():
    """79/31/141 with 4 equally spaced planets: lines only at multiples of 4 (McFadden-Smith),
    so 140 (|c_1| = 0.120), 144 (|c_3| = 0.086) and 136 (|c_5| = 0.040, 0.33 of |c_1|); 141
    itself is absent."""
    orders = [e.order for e in expected_mesh_lines(_set(79, 31, 141, 4), 1)]
    assert orders == [140.0, 144.0, 136.0]


def test_in_phase_set_shows_the_mesh_order_and_its_neighbours_n_apart():
    """80/30/140 with 4 planets is in phase (140 a multiple of 4): |c_0| = 1/8 at 140 and
    |c_4| = 1/16 (half of it) at 136 and 144."""
    lines = expected_mesh_lines(_set(80, 30, 140, 4), 1)
    assert [e.order for e in lines] == [140.0, 136.0, 144.0]
    assert [e.share for e in lines] == pytest.approx([1.0, 0.5, 0.5])


def test_window_coefficient_of_a_third_turn_window():
    """|c_1| = N^2 sin(pi/N) / (2 pi (N^2 - 1)) for N = 3: 9 (sqrt 3 / 2) / (16 pi)."""
    assert window_coefficient(1, 3) == pytest.approx(9 * math.sqrt(3) / 2 / (16 * math.pi))


def _angle_signal(x: np.ndarray, samples_per_rev: int) -> AngleSignal:
    return AngleSignal(signal=x, samples_per_rev=samples_per_rev, start_rev=0.0, max_order=250.0,
                       speed_range_hz=(5.0, 5.0), anti_alias_filtered=True, source="tachometer")


def test_mesh_lines_on_their_orders_pass_the_check():
    """Two lines at 140 and 144 (the sequentially phased 79/31/141 pattern) 40 dB over a white
    floor: the record shows the set."""
    rng = np.random.default_rng(3)
    p, r = 512, 40
    theta = np.arange(p * r) / p
    x = np.cos(2 * np.pi * 140 * theta) + 0.7 * np.cos(2 * np.pi * 144 * theta + 1.0)
    x = x + rng.normal(0.0, 0.5, x.size)
    assert check_mesh_lines(_angle_signal(x, p), _set(79, 31, 141, 4)).passed


def test_a_strong_line_between_orders_is_no_mesh_line():
    """A line at 140.3 (another machine's) leaks into the bins of 140 but peaks beside them;
    with noise only elsewhere, the set's mesh is missing."""
    rng = np.random.default_rng(4)
    p, r = 512, 40
    theta = np.arange(p * r) / p
    x = np.cos(2 * np.pi * 140.3 * theta) + 0.9 * np.cos(2 * np.pi * 143.7 * theta)
    x = x + rng.normal(0.0, 0.5, x.size)
    check = check_mesh_lines(_angle_signal(x, p), _set(79, 31, 141, 4))
    assert not check.passed
    assert sorted(round(order, 2) for order, _ in check.strongest[:2]) == [140.3, 143.7]


def test_a_set_whose_expected_line_is_a_shaft_harmonic_needs_only_its_other_line():
    """20/40/100 with 3 planets: the sun turns 6 times per carrier turn, so the expected 102 is
    also the sun shaft's 17th harmonic and is not read; the one line left, 99, is enough."""
    rng = np.random.default_rng(5)
    p, r = 512, 40
    theta = np.arange(p * r) / p
    x = np.cos(2 * np.pi * 99 * theta) + np.cos(2 * np.pi * 102 * theta)
    check = check_mesh_lines(_angle_signal(x + rng.normal(0.0, 0.5, x.size), p),
                             _set(20, 40, 100, 3))
    assert check.needed == 1 and check.passed
    assert 102.0 not in [rd.line.order for rd in check.readings]
