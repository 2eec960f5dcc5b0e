"""The diagnosis feature vector: fixed names and order, finite values, and the physics it carries."""

from __future__ import annotations

import functools

import numpy as np

from diagnostics.attribution.families import MEMBERS
from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.learned.features import (
    FEATURE_NAMES,
    INDICATOR_FEATURES,
    MEMBER_FEATURES,
    diagnosis_features,
)
from tests.diagnostics.learned.conftest import record


@functools.cache
def features_of(gearset: str = "paper", member: str | None = None,
                planet: int | None = None) -> dict[str, float]:
    rec = record(gearset, member, planet)
    context = gear_context(rec)
    values = diagnosis_features(diagnose(rec, context), context)
    assert values.shape == (len(FEATURE_NAMES),)
    return dict(zip(FEATURE_NAMES, values.tolist(), strict=True))


def test_feature_names_are_unique_and_ordered_member_by_member() -> None:
    """Per member the same figures, sun then ring then planet, then the indicators and the
    tachometer flag: the order a saved model is checked against."""
    assert len(set(FEATURE_NAMES)) == len(FEATURE_NAMES)
    expected = [f"{m}_{f}" for m in MEMBERS for f in MEMBER_FEATURES]
    expected += [f"indicator_{k}" for k in INDICATOR_FEATURES] + ["tachometer"]
    assert list(FEATURE_NAMES) == expected
    assert MEMBERS == ("sun", "ring", "planet")


def test_features_are_finite_for_a_healthy_and_a_faulty_record() -> None:
    """Undetected families, a held member without lines and a saturated p-value all map to
    finite numbers (a NaN or an infinity would poison a model or be refused by it)."""
    for case in (("paper",), ("paper", "planet", 2)):
        values = np.array(list(features_of(*case).values()))
        assert np.all(np.isfinite(values)), case


def test_vector_length_does_not_depend_on_the_number_of_planets() -> None:
    """A 3-planet and a 4-planet set give vectors of the same names: nothing is per planet."""
    assert list(features_of("three")) == list(features_of("paper")) == list(FEATURE_NAMES)


def test_held_ring_has_no_family_of_its_own() -> None:
    """With the ring fixed its run-out moves no line off the healthy grid (H_r/c = 1): the ring's
    features say not judgeable and carry no line."""
    f = features_of("paper")
    assert f["ring_judgeable"] == 0.0
    assert f["ring_significant_lines"] == 0.0
    assert f["sun_judgeable"] == f["planet_judgeable"] == 1.0


def test_planet_fault_is_detected_and_lives_in_one_planet_window() -> None:
    """A planet run-out modulates that planet's meshes only (McFadden 1991): its family is
    detected and its band energy sits mostly in one planet's window (top share times N well
    above 1), while the healthy record's planet family is not detected."""
    faulty, healthy = features_of("paper", "planet", 2), features_of("paper")
    assert faulty["planet_detected"] == 1.0 and healthy["planet_detected"] == 0.0
    assert faulty["planet_neg_log10_p_noise"] > 10.0 > healthy["planet_neg_log10_p_noise"]
    assert faulty["planet_family_snr_db"] > 20.0 and healthy["planet_family_snr_db"] == 0.0
    assert faulty["planet_top_share_ratio"] > 1.5


def test_sun_fault_is_spread_evenly_over_the_planet_windows() -> None:
    """A sun run-out modulates every sun-planet mesh alike: its family's energy is shared
    evenly by the N windows (top share times N near 1)."""
    f = features_of("paper", "sun")
    assert f["sun_detected"] == 1.0
    assert abs(f["sun_top_share_ratio"] - 1.0) < 0.2
