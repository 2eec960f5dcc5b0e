"""A long record diagnosed in segments: the segment rule and the majority combination.

Records come from the kinematic window model of ``bench/independent_generator.py`` (shares no
code with ``diagnostics``): the paper's 80/30/140 set with four planets, ring fixed, carrier at
10 rev/s, 12 kHz, sun and ring meshes both seen, and a once-per-revolution tachometer. Segments
are made short (``max_segment_samples = 2**16``, 5.5 s, 55 carrier revolutions, twice what the
resolution check asks of this set) so that each test runs in seconds.
"""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest

from bench.independent_generator import (
    Machine,
    PlanetarySet,
    RunOut,
    pulse_train,
    transducer_signal,
)
from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.recordings.recording import Recording
from diagnostics.segmented import _groups, diagnose_segments, minimum_segment_samples
from diagnostics.settings import DiagnosisSettings

FS = 12_000.0
CARRIER_HZ = 10.0
SEGMENT = 2**16
SETTINGS = DiagnosisSettings(max_segment_samples=SEGMENT)
MACHINE = Machine(PlanetarySet.equally_spaced(80, 30, 140, 4, fixed="ring"),
                  sun_mesh_gain=0.5, ring_mesh_gain=1.0)
PLANET_1 = RunOut("planet", 1, am_depth=0.2)
SUN = RunOut("sun", am_depth=0.2)
TABLES = {"gearset": {"sun_teeth": 80, "planet_teeth": 30, "ring_teeth": 140, "n_planets": 4,
                      "fixed": "ring", "pressure_angle_deg": 22.5},
          "operating": {"mesh_frequency_hz": 140 * CARRIER_HZ, "sun_torque_nm": 500.0}}


def piece(fault: RunOut | None, first: int, n: int, seed: int = 0,
          constant: bool = False) -> Recording:
    """Samples ``first .. first + n - 1`` of the gearbox's record with ``fault``, noise 0.05."""
    t = (first + np.arange(n)) / FS
    revs = CARRIER_HZ * t
    accel = transducer_signal(MACHINE, fault, 2.0 * math.pi * revs)
    accel += np.random.default_rng(seed).normal(0.0, 0.05, n)
    if constant:
        accel[:] = 0.0
    tach = pulse_train(revs, np.full(n, CARRIER_HZ), FS)
    return Recording(FS, first / FS, accel, tach, {}, TABLES)


CONTEXT = gear_context(piece(None, 0, 1000))


def pieces(*faults: RunOut | None, n: int = SEGMENT) -> list[Recording]:
    """Consecutive pieces of ``n`` samples, one per fault given (None: healthy)."""
    return [piece(f, k * n, n, seed=k) for k, f in enumerate(faults)]


def test_a_segment_holds_the_revolutions_the_resolution_check_needs() -> None:
    """The 80/30/140 families are 1/12 order apart from each other and the grid: 24 revolutions
    separate them by two bins, two more are lost at a segment's ends; at 10 rev/s and 12 kHz
    that is 26 x 1200 samples."""
    assert minimum_segment_samples(piece(None, 0, 50_000), CONTEXT) == pytest.approx(26 * 1200,
                                                                              rel=1e-3)
    assert SEGMENT > 26 * 1200


def test_a_record_of_one_segment_is_diagnosed_exactly_as_diagnose_does() -> None:
    """Short records keep today's report byte for byte: segmenting starts past the setting."""
    record = piece(PLANET_1, 0, SEGMENT)
    whole = diagnose(record, CONTEXT, settings=SETTINGS)
    segmented = diagnose_segments([record], CONTEXT, settings=SETTINGS)
    assert segmented.report.model_dump_json() == whole.report.model_dump_json()
    assert segmented.report.attributions[0].planet == 1


def test_a_long_planet_fault_record_is_attributed_to_its_planet() -> None:
    """Cut into three segments, each shows the planet-1 family: planet 1, found in 3 of 3."""
    record = piece(PLANET_1, 0, 3 * SEGMENT)
    report = diagnose_segments(record, CONTEXT, settings=SETTINGS).report
    top = report.attributions[0]
    assert (top.source, top.planet) == ("planet", 1)
    assert [a.source for a in report.attributions] == ["planet"]
    assert any("planet 1 run-out found in 3 of 3 segments" in w for w in report.warnings)
    assert "diagnosed in 3 segments" in report.warnings[0]
    assert report.record.duration_s == pytest.approx(3 * SEGMENT / FS)


def test_the_summary_covers_the_whole_record() -> None:
    """Duration is the record's; revolutions the segments' whole revolutions summed, at most
    the record's revolutions and at most two fewer per segment."""
    record = piece(None, 0, 3 * SEGMENT)
    summary = diagnose_segments(record, CONTEXT, settings=SETTINGS).report.record
    total_revs = 3 * SEGMENT / FS * CARRIER_HZ
    assert summary.duration_s == pytest.approx(3 * SEGMENT / FS)
    assert total_revs - 3 * 2 <= summary.revolutions <= total_revs
    assert summary.carrier_revolutions == summary.revolutions


def test_a_member_found_in_most_segments_is_attributed_with_the_median_confidence() -> None:
    """Faulty, faulty, healthy: planet 1 in 2 of 3 segments is a majority; its confidence is
    the median of the segments' (0 for the healthy one)."""
    parts = pieces(PLANET_1, PLANET_1, None)
    alone = [diagnose(p, CONTEXT, settings=SETTINGS).report for p in parts]
    confidences = [r.attributions[0].confidence if r.attributions else 0.0 for r in alone]
    assert [bool(r.attributions) for r in alone] == [True, True, False]
    report = diagnose_segments(parts, CONTEXT, settings=SETTINGS).report
    top = report.attributions[0]
    assert (top.source, top.planet) == ("planet", 1)
    assert top.confidence == pytest.approx(statistics.median(confidences), abs=1e-4)
    strongest = max(alone[:2], key=lambda r: max(e.snr_db for e in r.attributions[0].evidence))
    assert top.evidence == strongest.attributions[0].evidence
    assert any("found in 2 of 3 segments (1, 2)" in w for w in report.warnings)


def test_segments_that_disagree_give_ambiguities_not_attributions() -> None:
    """Planet, sun, healthy: each run-out is found in 1 of 3 segments, not a majority, so
    neither is attributed and each ambiguity names its segment."""
    parts = pieces(PLANET_1, SUN, None)
    alone = [[a.source for a in diagnose(p, CONTEXT, settings=SETTINGS).report.attributions]
             for p in parts]
    assert alone == [["planet"], ["sun"], []]
    report = diagnose_segments(parts, CONTEXT, settings=SETTINGS).report
    assert report.attributions == ()
    assert report.healthy
    assert any("planet run-out is found in 1 of 3 segments only (1:" in a
               for a in report.ambiguities)
    assert any("sun run-out is found in 1 of 3 segments only (2:" in a
               for a in report.ambiguities)


def test_a_short_last_stretch_joins_the_last_segment() -> None:
    """Two segments and 10 000 samples (8 revolutions, fewer than the 26 a segment needs): the
    stretch is analysed with the second segment, not alone and not dropped."""
    record = piece(PLANET_1, 0, 2 * SEGMENT + 10_000)
    report = diagnose_segments(record, CONTEXT, settings=SETTINGS).report
    assert "diagnosed in 2 segments" in report.warnings[0]
    assert "joined to the last segment" in report.warnings[0]
    assert report.record.duration_s == pytest.approx((2 * SEGMENT + 10_000) / FS)
    assert report.record.revolutions > (2 * SEGMENT + 8_000) / FS * CARRIER_HZ - 4


def test_a_dead_segment_after_the_first_is_left_out_with_a_warning() -> None:
    """A sensor that goes quiet in the third segment: that segment cannot be diagnosed, the
    other two still are, and the report says which stretch was left out."""
    parts = [*pieces(PLANET_1, PLANET_1), piece(None, 2 * SEGMENT, SEGMENT, constant=True)]
    report = diagnose_segments(parts, CONTEXT, settings=SETTINGS).report
    assert (report.attributions[0].source, report.attributions[0].planet) == ("planet", 1)
    assert any(w.startswith("segment 3 (") and "constant" in w for w in report.warnings)
    assert report.record.duration_s == pytest.approx(3 * SEGMENT / FS)


def test_pieces_longer_than_a_segment_are_cut_and_short_ones_joined() -> None:
    """Pieces of 0.25 and 1.5 segments make segments of the setting's length whatever the
    reader's piece size: 4 x 0.25 + 2 x 1.5 = 4 segments, the last two each exactly one."""
    sizes = [SEGMENT // 4] * 4 + [3 * SEGMENT // 2] * 2
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    parts = [piece(None, int(s), n, seed=k) for k, (s, n) in enumerate(zip(starts, sizes,
                                                                                  strict=True))]
    groups = list(_groups(iter(parts), SEGMENT, 26 * 1200, [False]))
    assert [g.n_samples for g in groups] == [SEGMENT] * 4
    assert [g.start_time_s for g in groups] == pytest.approx([k * SEGMENT / FS for k in range(4)])
    joined = np.concatenate([g.acceleration_m_s2 for g in groups])
    assert np.array_equal(joined, np.concatenate([p.acceleration_m_s2 for p in parts]))
    report = diagnose_segments(parts, CONTEXT, settings=SETTINGS).report
    assert "diagnosed in 4 segments" in report.warnings[0]
    assert report.record.duration_s == pytest.approx(sum(sizes) / FS)


@pytest.mark.parametrize("fault", [None, PLANET_1], ids=["healthy", "planet 1"])
def test_a_long_record_is_judged_as_the_same_record_diagnosed_whole(fault: RunOut | None
                                                                    ) -> None:
    """Three segments against the record diagnosed whole: the same fields, members, unjudged
    ring (held, no baseline), judged members, qualification, speed method, and the carrier's
    10 rev/s within 0.5 %."""
    record = piece(fault, 0, 3 * SEGMENT)
    whole = diagnose(record, CONTEXT, settings=SETTINGS).report
    long = diagnose_segments(record, CONTEXT, settings=SETTINGS).report
    assert "diagnosed in 3 segments" in long.warnings[0]
    assert long.model_dump().keys() == whole.model_dump().keys()
    assert [(a.source, a.planet) for a in long.attributions] == \
        [(a.source, a.planet) for a in whole.attributions] == \
        ([] if fault is None else [("planet", 1)])
    assert [u.member for u in long.unjudged] == [u.member for u in whole.unjudged] == ["ring"]
    assert long.unjudged == whole.unjudged
    assert long.judged_members == whole.judged_members == ("sun", "planet")
    assert long.healthy == whole.healthy == (fault is None)
    assert long.healthy_qualification == whole.healthy_qualification
    assert (long.healthy_qualification is None) == (fault is not None)
    assert long.record.speed_source == whole.record.speed_source == "tachometer"
    assert long.record.speed_method == whole.record.speed_method == "tachometer"
    assert long.record.speed_hz == pytest.approx(CARRIER_HZ, rel=5e-3)
    assert long.record.speed_hz == pytest.approx(whole.record.speed_hz, rel=5e-3)
    assert [f.member for f in long.families] == [f.member for f in whole.families]
    assert long.orders == whole.orders
