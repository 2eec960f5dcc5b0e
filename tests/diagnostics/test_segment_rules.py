"""Every field of a long record's combined report is set from its segments by a stated rule.

The segment reports are written here by hand, each field with a distinctive value (a test
checks that none is left at its default in every segment, so a field added to the report model
must get one here), combined by :func:`diagnostics.segmented.combine_reports`, and the result
compared field by field, recursively through the nested models, with what the rules of
docs/diagnostics.md ("Long records") give, worked out by hand below.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel

from diagnostics.report import (
    Attribution,
    BaselineComparison,
    DiagnosisReport,
    Evidence,
    FamilySummary,
    KnownLineSummary,
    OrdersUsed,
    RecordSummary,
    UnjudgedMember,
)
from diagnostics.segmented import RULES, Rule, _Segment, combine_reports, missing_rules

DOCS = Path(__file__).resolve().parents[2] / "docs" / "diagnostics.md"
FS = 12_000.0
SEGMENT_SAMPLES = 131_072
ORDERS = OrdersUsed(mesh=140.0, sun=1.75, ring=1.0, planet=4.6667, planet_pass=4.0)
RING_HELD = "held member (H_r/c = 1): a baseline record of the same gearbox would judge it"


def line(order: float, snr_db: float, family: str = "planet") -> Evidence:
    return Evidence(order=order, family=family, amplitude=snr_db / 1000, snr_db=snr_db)


def planet_2(confidence: float, snr_db: float, modulation: str, fm: float) -> Attribution:
    return Attribution(
        source="planet", planet=2, confidence=confidence, modulation=modulation,
        evidence=(Evidence(order=135.333, family="planet", amplitude=0.02, snr_db=snr_db,
                           kind="summed-power", lines=4, p_noise=1e-7),
                  line(135.333, snr_db - 1)),
        planet_shares=(0.1, snr_db / 30, 0.2, 0.1), fm_fraction=fm,
        coincides_with=("sun",), decided_by="planet-pass windows",
        score_log10_p_noise=-snr_db, unexplained_margin_db=snr_db - 3)


def ring_change(confidence: float, snr_db: float) -> Attribution:
    return Attribution(source="ring", confidence=confidence, modulation="am",
                       evidence=(Evidence(order=141.0, family="ring", amplitude=0.01,
                                          snr_db=snr_db, kind="baseline-change"),),
                       method="baseline-change")


def family(member: str, tested: int, significant: int, energy: float, snr: float | None,
           judgeable: bool, rule: str | None) -> FamilySummary:
    return FamilySummary(member=member, order={"sun": 1.75, "ring": 1.0, "planet": 4.6667}[member],
                         lines_tested=tested, lines_significant=significant, energy_ratio=energy,
                         strongest_snr_db=snr, judgeable=judgeable, detection_rule=rule)


SHAFT = "input shaft x35"


def comparison(gain: float, change: float, changed: int) -> BaselineComparison:
    return BaselineComparison(gain_ratio=gain, gain_phase_deg=gain * 10, slope_per_order=-gain / 100,
                              speed_ratio=gain / 100 + 0.99, lines_compared=21,
                              relative_change=change, changed_lines=changed, phase_compared=False)


def segment_reports() -> list[DiagnosisReport]:
    """Three segments: planet 2 in segments 1 and 2, the ring (against a baseline) in 1 and 3,
    the sun in 3 only; the sun unjudged in segment 2, the planet in segment 3."""
    def report(k: int, duration: float, revolutions: float, speed: float, source: str,
               method: str, attributions: tuple, ambiguities: tuple, warnings: tuple,
               indicators: dict, families: tuple, unjudged: tuple, known: tuple,
               qualification: str | None = None,
               baseline: BaselineComparison | None = None) -> DiagnosisReport:
        return DiagnosisReport(
            record=RecordSummary(format="mcap", sample_rate_hz=FS, duration_s=duration,
                                 carrier_revolutions=0.0, speed_source=source,
                                 reference_shaft="input", revolutions=revolutions,
                                 source="long.mcap", speed_hz=speed, speed_method=method),
            orders=ORDERS, attributions=attributions, ambiguities=ambiguities,
            warnings=warnings, indicators=indicators, families=families, healthy=False,
            unjudged=unjudged, judged_members=("ring",), healthy_qualification=qualification,
            known_lines=known, baseline=baseline)

    return [
        report(1, 10.0, 30.0, 3.0, "tachometer", "tachometer",
               (ring_change(0.99, 9.0), planet_2(0.9, 15.0, "am", 0.1)),
               ("amb-a",), ("w-x",), {"rms": 1.0, "kurtosis": 3.0},
               (family("sun", 90, 0, 0.01, None, True, None),
                family("planet", 100, 3, 0.1, 15.0, True, "strong line")),
               (), (KnownLineSummary(order=35.0, label=SHAFT, source="shaft", amplitude=0.01,
                                     snr_db=12.0, explains=("sun: a",)),),
               baseline=comparison(1.05, 0.002, 3)),
        report(2, 10.0, 28.0, 2.8, "tachometer", "tachometer",
               (planet_2(0.95, 18.0, "am+fm", 0.4),),
               ("amb-a", "amb-b"), (), {"rms": 2.0, "kurtosis": 4.0, "na4": 5.0},
               (family("sun", 94, 1, 0.03, 7.0, False, None),
                family("planet", 104, 5, 0.3, 18.0, True, "strong line")),
               (UnjudgedMember(member="sun", reason="near the grid in segment 2"),),
               (KnownLineSummary(order=35.0002, label=SHAFT, source="shaft", amplitude=0.03,
                                 snr_db=14.0, explains=("sun: a", "planet: b")),),
               qualification="healthy as far as ..."),
        report(3, 12.0, 33.0, 2.75, "declared", "refined from the mesh lines",
               (Attribution(source="sun", confidence=0.97, modulation="fm",
                            evidence=(line(141.75, 14.0, "sun"),)), ring_change(0.98, 11.0)),
               ("amb-a",), ("w-y",), {"rms": 4.0, "kurtosis": 5.0},
               (family("sun", 98, 2, 0.05, 14.0, True, "weak lines"),
                family("planet", 110, 0, 0.2, None, False, None)),
               (UnjudgedMember(member="planet", reason="planet near the grid"),),
               (KnownLineSummary(order=35.0004, label=SHAFT, source="shaft"),
                KnownLineSummary(order=50.0, label="mains", source="line frequency",
                                 amplitude=0.02, snr_db=9.0)),
               baseline=comparison(1.09, 0.004, 4)),
    ]


def segments() -> list[_Segment]:
    starts = [0.0, 10.0, 20.0]
    return [_Segment(k + 1, starts[k], r.record.duration_s, r)
            for k, r in enumerate(segment_reports())]


def expected_report() -> DiagnosisReport:
    """What the rules give, by hand: ring (against the baseline) 2 of 3 at the median of
    (0.99, 0, 0.98), planet 2 of 3 at the median of (0.9, 0.95, 0) with segment 2's evidence
    (the strongest), the sun 1 of 3 not attributed; the sun unjudged (segment 2), the planet's
    unjudged dropped (it is attributed); speed 91 revolutions over 10 + 10 + 12 s of them."""
    reports = segment_reports()
    strongest = reports[1].attributions[0]
    return DiagnosisReport(
        record=RecordSummary(format="mcap", sample_rate_hz=FS, duration_s=32.0,
                             carrier_revolutions=0.0, speed_source="declared",
                             reference_shaft="input", revolutions=91.0, source="long.mcap",
                             speed_hz=round(91.0 / (30 / 3.0 + 28 / 2.8 + 33 / 2.75), 6),
                             speed_method="tachometer (segments 1, 2); refined from the mesh "
                                          "lines (segment 3)"),
        orders=ORDERS,
        attributions=(ring_change(0.98, 11.0), strongest.model_copy(update={"confidence": 0.9})),
        ambiguities=("a sun run-out is found in 1 of 3 segments only (3: 20.0-32.0 s), not in "
                     "most: not attributed; a fault that comes and goes with the load, or a "
                     "chance detection - compare a repeated record", "amb-a", "segment 2: amb-b"),
        warnings=(f"diagnosed in 3 segments of about {SEGMENT_SAMPLES / FS:.1f} s "
                  f"({SEGMENT_SAMPLES} samples, DiagnosisSettings.max_segment_samples or the "
                  "resolution's minimum): the order resolution is a segment's, and a member is "
                  "attributed when most segments find it",
                  "ring run-out (against the baseline) found in 2 of 3 segments (1, 3); its "
                  "confidence is the median over the segments, its evidence that of the "
                  "strongest",
                  "planet 2 run-out found in 2 of 3 segments (1, 2); its confidence is the median "
                  "over the segments, its evidence that of the strongest",
                  "segment 1: w-x", "segment 3: w-y"),
        indicators={"rms": 2.0, "kurtosis": 4.0, "na4": 5.0},
        families=(family("sun", 94, 1, 0.03, 10.5, False, None),
                  family("planet", 104, 3, 0.2, 16.5, False, "strong line")),
        healthy=False,
        unjudged=(UnjudgedMember(member="sun", reason="segment 2: near the grid in segment 2"),),
        judged_members=("ring", "planet"),
        healthy_qualification=None,
        known_lines=(KnownLineSummary(order=35.0002, label=SHAFT, source="shaft", amplitude=0.02,
                                      snr_db=13.0, explains=("sun: a", "planet: b")),
                     KnownLineSummary(order=50.0, label="mains", source="line frequency",
                                      amplitude=0.02, snr_db=9.0)),
        baseline=BaselineComparison(gain_ratio=1.07, gain_phase_deg=10.7, slope_per_order=-0.0107,
                                    speed_ratio=1.0007, lines_compared=21, relative_change=0.003,
                                    changed_lines=4, phase_compared=False))


def fields(value: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """(path, value) of every field, recursively through models and tuples of models."""
    if isinstance(value, BaseModel):
        for name in type(value).model_fields:
            yield from fields(getattr(value, name), f"{path}.{name}" if path else name)
    elif isinstance(value, tuple) and value and all(isinstance(v, BaseModel) for v in value):
        yield path, len(value)
        for i, v in enumerate(value):
            yield from fields(v, f"{path}[{i}]")
    else:
        yield path, value


def model_paths(model: type[BaseModel], prefix: str = "") -> Iterator[tuple[type[BaseModel], str]]:
    """(model, field) of the report model, through the models its rules combine field by field."""
    for name in model.model_fields:
        yield model, name
        nested = RULES[model][name].nested
        if nested is not None:
            yield from model_paths(nested)


def combined() -> DiagnosisReport:
    return combine_reports(segments(), [], 32.0, SEGMENT_SAMPLES, False)


def test_every_field_has_a_rule() -> None:
    assert missing_rules() == []
    assert {m for m, _ in model_paths(DiagnosisReport)} == set(RULES)


def test_a_field_without_a_rule_is_named() -> None:
    """A field added to the report, or to a model combined field by field, without a rule."""
    class WithNewField(DiagnosisReport):
        new_field: RecordSummary | None = None

    assert missing_rules(WithNewField, {**RULES, WithNewField: RULES[DiagnosisReport]}) == [
        "WithNewField.new_field"]
    rules = {**RULES, Attribution: {k: v for k, v in RULES[Attribution].items()
                                    if k != "fm_fraction"}}
    assert missing_rules(rules=rules) == ["Attribution.fm_fraction"]
    taken_as_sum = {**RULES, DiagnosisReport: {**RULES[DiagnosisReport],
                                               "orders": Rule("summed", lambda v, g, d: v[0])}}
    assert missing_rules(rules=taken_as_sum)[0].startswith("DiagnosisReport.orders (holds a model")


def test_the_segments_give_every_field_a_distinctive_value() -> None:
    """A field left at its default in every segment could not show that the combination
    forgot it: each field of each model is set in some segment (extend segment_reports for a
    new field)."""
    seen: dict[tuple[type[BaseModel], str], bool] = {}

    def visit(obj: BaseModel) -> None:
        for name, field in type(obj).model_fields.items():
            value = getattr(obj, name)
            key = (type(obj), name)
            seen[key] = seen.get(key, False) or field.is_required() or value != field.default
            for v in value if isinstance(value, tuple) else (value,):
                if isinstance(v, BaseModel):
                    visit(v)

    for r in segment_reports():
        visit(r)
    wanted = set(model_paths(DiagnosisReport))
    assert wanted <= set(seen)
    assert [f"{m.__name__}.{n}" for (m, n) in wanted if not seen[(m, n)]] == []


def test_every_field_of_the_combined_report_is_what_its_rule_gives() -> None:
    """Field by field, nested too: the combined report against the hand-worked one."""
    got, want = dict(fields(combined())), dict(fields(expected_report()))
    assert set(got) == set(want)
    wrong = {path: (got[path], want[path]) for path in want
             if not (got[path] == pytest.approx(want[path]) if isinstance(want[path], float)
                     else got[path] == want[path])}
    assert wrong == {}


def test_segments_of_a_healthy_machine_qualify_healthy_as_a_short_record_does() -> None:
    """No attribution, the ring unjudged (held, no baseline) in every segment: unjudged ring,
    judged sun and planet and the qualification of a single record."""
    reports = [r.model_copy(update={"attributions": (), "unjudged": (
        UnjudgedMember(member="ring", reason=RING_HELD),)}) for r in segment_reports()]
    segs = [_Segment(s.number, s.start_s, s.duration_s, r) for s, r in zip(segments(), reports,
                                                                            strict=True)]
    report = combine_reports(segs, [], 32.0, SEGMENT_SAMPLES, False)
    assert report.healthy
    assert report.unjudged == (UnjudgedMember(member="ring", reason=RING_HELD),)
    assert report.judged_members == ("sun", "planet")
    assert report.healthy_qualification == ("healthy as far as the sun and planet go; ring "
                                            "cannot be judged from this record")


def test_a_value_that_must_agree_and_does_not_is_refused() -> None:
    segs = segments()
    other = segs[1].report.model_copy(update={"orders": ORDERS.model_copy(update={"mesh": 141.0})})
    segs[1] = _Segment(2, 10.0, 10.0, other)
    with pytest.raises(ValueError, match="identical in every segment"):
        combine_reports(segs, [], 32.0, SEGMENT_SAMPLES, False)


def docs_rules() -> dict[str, str]:
    """The rows ``| `Model.field` | rule |`` of docs/diagnostics.md's "Long records" table."""
    text = DOCS.read_text()
    section = text[text.index("## Long records"):]
    section = section[:section.index("\n## ", 3)]
    return {m.group(1): m.group(2).strip() for m in
            re.finditer(r"^\| `(\w+\.\w+)` \| (.*) \|$", section, re.MULTILINE)}


def test_the_docs_table_states_every_rule() -> None:
    rows = docs_rules()
    want = {f"{m.__name__}.{n}": RULES[m][n].text for m, n in model_paths(DiagnosisReport)}
    assert {k: rows.get(k) for k in want if rows.get(k) != want[k]} == {}
    assert set(rows) == set(want)

