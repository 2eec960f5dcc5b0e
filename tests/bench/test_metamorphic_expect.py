"""The no-tachometer relation's expectation on report dicts: a member the variant cannot judge."""

from __future__ import annotations

from bench.metamorphic import RELATIONS

RING = {"source": "ring", "planet": None}
UNJUDGED_RING = {"member": "ring", "reason": "only line magnitudes can be compared"}


def expect(original: dict, variant: dict) -> tuple[str, str]:
    verdict = RELATIONS["no-tachometer"].expect(original, [{**variant, "_variant": "v"}], {})
    return verdict.status, verdict.reason


def test_a_member_unjudged_in_the_variant_is_not_applicable() -> None:
    """The held ring found with the tachometers and unjudged without: nothing left to compare."""
    status, reason = expect({"attributions": [RING]},
                            {"attributions": [], "unjudged": [UNJUDGED_RING]})
    assert status == "not-applicable" and "ring unjudged in the variant" in reason


def test_a_member_that_reads_healthy_in_the_variant_is_a_violation() -> None:
    """The ring judged (not in unjudged) and not named: the relation is violated."""
    status, _ = expect({"attributions": [RING]}, {"attributions": [], "unjudged": []})
    assert status == "violated"


def test_a_new_member_beside_an_unjudged_one_is_a_violation() -> None:
    """The ring unjudged, but the sun named where the original names no sun: violated."""
    status, reason = expect({"attributions": [RING]},
                            {"attributions": [{"source": "sun", "planet": None}],
                             "unjudged": [UNJUDGED_RING]})
    assert status == "violated" and "sun" in reason


def test_the_other_members_are_still_compared() -> None:
    """The ring unjudged and planet 2 named as planet (number dropped): holds for the planet."""
    status, _ = expect({"attributions": [RING, {"source": "planet", "planet": 2}]},
                       {"attributions": [{"source": "planet", "planet": None}],
                        "unjudged": [UNJUDGED_RING]})
    assert status == "holds"
