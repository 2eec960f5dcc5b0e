"""The readable report of `sidebands diagnose`: says where the speed came from, counts the right shaft."""

from __future__ import annotations

import pytest

from diagnostics.report import (
    Attribution,
    DiagnosisReport,
    Evidence,
    KnownLineSummary,
    OrdersUsed,
    RecordSummary,
    UnjudgedMember,
)
from service.report_text import format_report


def report(**record: object) -> DiagnosisReport:
    """A healthy report of an 8.4 s record; ``record`` replaces fields of its summary."""
    summary = {"format": "mcap", "sample_rate_hz": 20000.0, "duration_s": 8.4,
               "carrier_revolutions": 24.0, "revolutions": 24.0, "speed_source": "tachometer",
               **record}
    return DiagnosisReport(record=RecordSummary(**summary),
                           orders=OrdersUsed(mesh=140.0, sun=1.75, ring=1.0, planet=140 / 30,
                                             planet_pass=4.0),
                           attributions=(), ambiguities=(), warnings=(), indicators={"rms": 1.0})


@pytest.mark.parametrize(("source", "words"), [
    ("tachometer", "speed from the tachometer"),
    ("declared", "speed from the declared operating point"),
])
def test_speed_source_is_said_in_words(source: str, words: str) -> None:
    """'speed from declared' told a user nothing: the report names the tachometer or the declared
    operating point."""
    assert format_report(report(speed_source=source)).splitlines()[0].endswith(words)


def test_held_carrier_counts_the_reference_shaft_revolutions() -> None:
    """With the carrier held the carrier makes no revolution; the line names the reference shaft
    (the sun) and its own revolutions, not '0 sun revolutions'."""
    text = format_report(report(carrier_revolutions=0.0, reference_shaft="sun", revolutions=30.0))
    assert "30 sun revolutions" in text


def test_a_speed_tracked_from_the_mesh_is_said_with_its_value() -> None:
    """Without a tachometer the speed used may differ from the declared one (refined, tracked):
    the line says how it was obtained and what it was."""
    text = format_report(report(speed_source="declared", speed_hz=2.857143,
                                speed_method="tracked from the mesh line of order 140"))
    assert text.splitlines()[0].endswith("speed from the declared operating point, tracked from "
                                         "the mesh line of order 140 (2.8571 rev/s)")


def test_an_unjudged_member_qualifies_the_healthy_verdict() -> None:
    """A held ring without a baseline cannot be judged: the table says what 'healthy' covers and
    lists the ring with its reason, rather than a bare 'healthy'."""
    text = format_report(report().model_copy(update={
        "unjudged": (UnjudgedMember(member="ring", reason="held member, no baseline"),),
        "judged_members": ("sun", "planet"),
        "healthy_qualification": "healthy as far as the sun and planet go; ring cannot be "
                                 "judged from this record"}))
    assert "verdict: healthy as far as the sun and planet go" in text
    assert "cannot be judged: ring - held member, no baseline" in text
    assert "verdict: healthy - no member judged faulty" not in text


def test_a_summed_power_evidence_is_shown_as_such() -> None:
    """An energy detection's evidence is a summed power of several lines, not one line's SNR."""
    ev = Evidence(order=145.667, family="summed power of the 4 strongest first-order H_p/c lines",
                  amplitude=0.02, snr_db=15.0, kind="summed-power", lines=4, p_noise=1e-6)
    att = Attribution(source="planet", confidence=1.0, modulation="am", evidence=(ev,))
    text = format_report(report().model_copy(update={"attributions": (att,), "healthy": False}))
    assert "summed power of the 4 strongest first-order H_p/c lines: 15 dB (noise p 1e-06)" in text


def test_a_known_line_that_explains_a_candidate_is_listed_with_what_it_took() -> None:
    """A declared line of the machine that falls on a sideband candidate is no evidence: the table
    names it, its source, its SNR and the candidate it took out, so a reader sees why a strong
    line did not count."""
    known = KnownLineSummary(order=143.667, label="carrier bearing cage", source="bearing",
                             amplitude=0.01, snr_db=31.2, explains=("planet: H_m + H_p/c - 1",))
    text = format_report(report().model_copy(update={"known_lines": (known,)}))
    assert ("known line: 143.667 carrier bearing cage (bearing, 31 dB); explains planet: "
            "H_m + H_p/c - 1") in text.splitlines()
