"""The calibration map of the attributions' confidence (diagnostics/attribution/calibration.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from diagnostics.attribution.calibration import (
    CalibrationInput,
    block_value,
    calibrated,
    calibrated_input,
    calibration_input,
    default_table,
    expected_calibration_error,
    fallback_score,
    fit_table,
    isotonic_blocks,
)
from diagnostics.attribution.line_statistics import noise_probability
from diagnostics.report import Attribution, Evidence


def _item(score: float, method: str = "sideband-family", tach: bool = True,
          named: bool = False) -> CalibrationInput:
    return CalibrationInput(method=method, score=score, tachometer=tach, planet_named=named)


def _labelled(seed: int = 3, n: int = 400) -> tuple[list[CalibrationInput], list[bool]]:
    """Scores whose chance of being right rises with the score: p = 1 - exp(-s / 5)."""
    rng = np.random.default_rng(seed)
    scores = rng.exponential(10.0, n)
    right = rng.random(n) < 1.0 - np.exp(-scores / 5.0)
    return [_item(float(s), tach=bool(i % 2)) for i, s in enumerate(scores)], list(map(bool, right))


def test_isotonic_blocks_pool_the_violators_and_shrink():
    # Scores 1, 2, 3 with labels right, wrong, right: 1 and 2 pool (1 of 2), 3 stays (1 of 1).
    blocks = isotonic_blocks([1.0, 2.0, 3.0], [True, False, True])
    assert [(b["right"], b["n"]) for b in blocks] == [(1, 2), (1, 1)]
    assert [b["p"] for b in blocks] == [pytest.approx(2 / 4), pytest.approx(2 / 3)]
    assert (blocks[0]["x_lo"], blocks[0]["x_hi"]) == (1.0, 2.0)


def test_shrinkage_that_breaks_the_order_is_pooled_again():
    # 49 of 50 right (p = 50/52) below one right alone (p = 2/3): pooled to 50 of 51.
    x = [float(i) for i in range(51)]
    right = [True] * 49 + [False] + [True]
    right[0] = True
    blocks = isotonic_blocks(x, right)
    ps = [b["p"] for b in blocks]
    assert ps == sorted(ps)
    assert blocks[-1]["p"] == pytest.approx((sum(b["right"] for b in blocks[-1:]) + 1)
                                            / (blocks[-1]["n"] + 2))


def test_map_is_monotone_and_inside_the_open_unit_interval():
    inputs, right = _labelled()
    table = fit_table(inputs, right, min_count=30)
    for key, blocks in table["strata"].items():
        xs = np.linspace(-1.0, 4.0, 500)
        values = [block_value(blocks, float(x)) for x in xs]
        assert all(b >= a for a, b in zip(values, values[1:], strict=False)), key
        assert all(0.0 < v < 1.0 for v in values), key


def test_all_right_is_never_certain():
    table = fit_table([_item(s) for s in (50.0, 80.0, 200.0)], [True, True, True])
    assert calibrated_input(_item(1e6), table) == pytest.approx(4 / 5)


def test_map_round_trips_its_fitted_table():
    # At the score of every block's own examples the map returns that block's shrunk share.
    inputs, right = _labelled()
    table = fit_table(inputs, right, min_count=10**6)        # only the pooled stratum
    blocks = table["strata"]["all"]
    assert list(table["strata"]) == ["all"]
    for b in blocks:
        inside = [(i, r) for i, r in zip(inputs, right, strict=True) if b["x_lo"] <= i.x <= b["x_hi"]]
        assert len(inside) == b["n"]
        assert sum(r for _, r in inside) == b["right"]
        assert all(calibrated_input(i, table) == pytest.approx(b["p"]) for i, _ in inside)


def test_strata_fall_back_to_the_more_general():
    inputs = [_item(10.0, method="baseline-change")] * 5 + [_item(10.0)] * 40
    right = [False] * 5 + [True] * 40
    table = fit_table(inputs, right, min_count=30)
    assert "baseline-change" not in table["strata"]             # 5 < 30: no map of its own
    assert "sideband-family|tachometer|no-planet" in table["strata"]
    # The baseline change is mapped by the pooled stratum (40 of 45 right at one score).
    assert calibrated_input(_item(10.0, method="baseline-change"), table) == pytest.approx(41 / 47)
    assert calibrated_input(_item(10.0), table) == pytest.approx(41 / 42)


def test_ece_against_a_hand_example():
    # Bin [0.2, 0.3): 0.25, 0.25 with one right: |0.5 - 0.25| = 0.25, weight 2/4.
    # Bin [0.9, 1.0]: 0.9 and 1.0 with both right: |1 - 0.95| = 0.05, weight 2/4.
    ece = expected_calibration_error([0.25, 0.25, 0.9, 1.0], [True, False, True, True])
    assert ece == pytest.approx(0.5 * 0.25 + 0.5 * 0.05)
    assert expected_calibration_error([0.7] * 10, [True] * 7 + [False] * 3) == pytest.approx(0.0)


def test_fallback_score_is_the_noise_probability_without_its_floor():
    # Where noise_probability is not yet at its floor the two agree.
    for snr_db, n in ((6.0, 10), (9.0, 40), (11.0, 4)):
        assert fallback_score(snr_db, n) == pytest.approx(-math.log10(noise_probability(snr_db, n)),
                                                          rel=0.02)
    # Far beyond it the score keeps growing: 30 dB is z^2 = 1000, -log10 p = 1000 log10 e - 1.
    assert fallback_score(30.0, 10) == pytest.approx(1000 * math.log10(math.e) - 1.0)


def test_calibrated_reads_an_attribution_and_its_json_form():
    evidence = (Evidence(order=87.0, family="x", amplitude=1.0, snr_db=15.0),
                Evidence(order=90.0, family="x", amplitude=1.0, snr_db=12.0))
    att = Attribution(source="planet", planet=2, confidence=1.0, modulation="am",
                      evidence=evidence)
    item = calibration_input(att, tachometer=True)
    assert item.planet_named and item.method == "sideband-family"
    assert item.score == pytest.approx(fallback_score(15.0, 2))
    assert calibration_input(att.model_dump(mode="json"), tachometer=True) == item
    value = calibrated(att, tachometer=True)
    assert 0.0 < value < 1.0
    assert value == calibrated_input(item, default_table())


def test_the_unclipped_score_wins_over_the_evidence():
    row = {"method": "sideband-family", "planet": None, "score_log10_p_noise": -42.0,
           "evidence": [{"snr_db": 3.0}], "unexplained_margin_db": 9.0}
    item = calibration_input(row, tachometer=False)
    assert item.score == 42.0 and item.margin_db == 9.0
    assert item.keys()[0] == "sideband-family|no-tachometer|no-planet|margin-high"
