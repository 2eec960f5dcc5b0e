"""The learned-baseline bench's populations: valid, distinct gear sets and judgeable faults only."""

from __future__ import annotations

import math

import numpy as np

from bench.learned import MAX_REVOLUTIONS, draw_gearsets, make_specs


def test_drawn_gear_sets_assemble_and_are_distinct() -> None:
    """Standard gears (Z_r = Z_s + 2 Z_p), equal spacing on the assembly grid ((Z_s + Z_r)/N
    whole), tip circles clear ((Z_s + Z_p) sin(pi/N) > Z_p + 2 modules), no two sets alike:
    the training and evaluation datasets are dealt from one such list, so they share none."""
    sets = draw_gearsets(np.random.default_rng(3), 6)
    keys = {(s["sun_teeth"], s["planet_teeth"], s["ring_teeth"], s["n_planets"]) for s in sets}
    assert len(keys) == 6
    for zs, zp, zr, n in keys:
        assert zr == zs + 2 * zp and (zs + zr) % n == 0 and zs != zp
        assert (zs + zp) * math.sin(math.pi / n) > zp + 2


def test_specs_fault_only_members_whose_family_can_be_seen() -> None:
    """The held member's run-out moves no line off the healthy grid: without a baseline record
    it cannot be told from healthy, so the bench draws none (a ring fault only on sun-fixed
    sets), and every record holds the revolutions its families need."""
    rng = np.random.default_rng(4)
    sets = draw_gearsets(rng, 4)
    specs = make_specs(rng, sets, 8)
    assert len(specs) == 32
    for s in specs:
        assert s["fault_member"] != s["gearset"]["fixed"]
        assert s["duration_s"] * s["carrier_hz"] <= MAX_REVOLUTIONS + 1e-9
    assert {s["fault_member"] for s in specs} >= {"healthy", "sun", "planet"}
