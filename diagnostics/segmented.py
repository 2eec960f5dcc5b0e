"""A record of any length, diagnosed piece by piece in bounded memory (docs/diagnostics.md,
"Long records").

:func:`diagnose_segments` takes a record as consecutive pieces (an iterable of
:class:`~diagnostics.recordings.recording.Recording`, such as
``diagnostics.recordings.segments.read_segments`` yields, or one record in memory) and
diagnoses it in *segments* of about :attr:`~diagnostics.settings.DiagnosisSettings.
max_segment_samples` samples, each with :func:`~diagnostics.diagnosis.diagnose`. Only each
segment's report is kept (and the first segment's :class:`~diagnostics.diagnosis.Diagnosis`,
for the plots), so that peak memory is that of two segments whatever the record's length.

Segments. Each holds ``max_segment_samples`` samples: longer pieces are cut (views, no copy),
shorter ones joined (a copy). A segment also holds at
least the revolutions the resolution check needs (:func:`~diagnostics.diagnosis.
check_record_length`, plus :data:`EDGE_REVOLUTIONS` lost to the whole revolutions at its ends), at
the lowest speed of the record's first stretch: a segment length below that is raised to it. A
last segment shorter than that is joined to the one before it. A record of one segment is
exactly :func:`~diagnostics.diagnosis.diagnose`'s result.

Combination. Every field of the report model, and of the models it holds that are combined
field by field, has a rule in :data:`RULES` (a :class:`Rule`: its text and its function): the
report is built from the segments' reports by these rules and nothing else, and a field
without a rule is an error at import (:func:`missing_rules`). Attributions follow the *majority
rule*: a member attributed in ``k > K / 2`` of ``K`` segments is attributed, with the median
confidence over the ``K`` segments (0 where it was not attributed), the planet most of them
name, and the evidence, modulation and planet shares of its strongest segment; one found in
fewer is an ambiguity. ``healthy``, ``unjudged``, ``judged_members`` and
``healthy_qualification`` follow from the combined attributions and the members unjudged in
any segment by the single record's function (:func:`~diagnostics.diagnosis.verdict`), so a
long record of a machine says what a short one says.

A segment after the first that cannot be diagnosed (a dead stretch: a constant channel, a
tachometer that stops) is left out with a warning naming it; errors of the first segment are
raised as :func:`~diagnostics.diagnosis.diagnose` raises them.
"""

from __future__ import annotations

import functools
import math
import statistics
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any, get_args

import numpy as np
from pydantic import BaseModel

from diagnostics.attribution.families import MemberOrders
from diagnostics.diagnosis import (
    Diagnosis,
    GearContext,
    diagnose,
    rank_attributions,
    reference_angle,
    verdict,
)
from diagnostics.errors import InputError, InsufficientDataError
from diagnostics.orders.order_spectrum import required_revolutions
from diagnostics.recordings.recording import Recording
from diagnostics.report import (
    Attribution,
    BaselineComparison,
    DiagnosisReport,
    FamilySummary,
    KnownLineSummary,
    RecordSummary,
    UnjudgedMember,
)
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings

#: Revolutions a segment may lose at its ends: order tracking keeps the whole revolutions
#: between the first and last tachometer angles, up to one at each end.
EDGE_REVOLUTIONS = 2


@dataclass(frozen=True)
class _Segment:
    """What is kept of one diagnosed segment: its number (1-based), time span and report."""

    number: int
    start_s: float
    duration_s: float
    report: DiagnosisReport


def diagnose_segments(segments: Iterable[Recording] | Recording, context: GearContext,
                      baseline: Recording | None = None,
                      baseline_context: GearContext | None = None, *,
                      settings: DiagnosisSettings | None = None) -> Diagnosis:
    """Diagnose a record given as consecutive pieces, segment by segment (module docstring).

    Parameters
    ----------
    segments : iterable of Recording, or Recording
        The record's consecutive pieces, in time order, of one sample rate and channel set
        (a reader's pieces, or one record in memory, which is cut into views).
    context : GearContext
        Gear set and operating point (:func:`~diagnostics.diagnosis.gear_context`).
    baseline : Recording, optional
        A healthy record, held whole: each segment is judged against it (a long baseline is
        read through its first piece by :func:`service.usecases.diagnose_source`).
    baseline_context : GearContext, optional
        The baseline's context (default ``context``).
    settings : DiagnosisSettings, optional
        The thresholds, and ``max_segment_samples`` (default
        :data:`~diagnostics.settings.DEFAULT_SETTINGS`).

    Returns
    -------
    Diagnosis
        The combined report; ``families`` and ``angle_signal`` (the plots) are the first
        segment's. One segment: exactly ``diagnose(record, ...)``.

    Raises
    ------
    InputError, InsufficientDataError
        No samples at all, or what :func:`~diagnostics.diagnosis.diagnose` raises for the first
        segment (or for a record too short for one).
    """
    settings = DEFAULT_SETTINGS if settings is None else settings
    parts = _parts(iter([segments]) if isinstance(segments, Recording) else iter(segments),
                   settings.max_segment_samples)
    first = next(parts, None)
    if first is None:
        raise InputError("the record holds no samples: give a recording with at least one "
                         "revolution of the reference shaft")
    second = next(parts, None)
    if second is None:                  # one segment: today's diagnosis, untouched
        return diagnose(first, context, baseline, baseline_context, settings=settings)

    min_samples = minimum_segment_samples(first, context, settings)
    target = max(settings.max_segment_samples, min_samples)
    kept: list[_Segment] = []
    skipped: list[str] = []
    total_s = 0.0
    head: Diagnosis | None = None
    merged_tail: list[bool] = [False]
    groups = _groups(_chain(first, second, parts), target, min_samples, merged_tail)
    del first, second
    for number, piece in enumerate(groups, start=1):
        start_s, duration_s = piece.start_time_s, piece.duration_s
        total_s += duration_s
        try:
            result = diagnose(piece, context, baseline, baseline_context, settings=settings)
        except InsufficientDataError as exc:
            if head is None:
                raise
            skipped.append(f"segment {number} ({_span(start_s, duration_s)}) was not "
                           f"diagnosed: {exc}")
            del piece
            continue
        del piece                       # before the next piece is read
        if head is None:
            head = result
        kept.append(_Segment(number, start_s, duration_s, result.report))
        del result
    assert head is not None
    if len(kept) == 1 and not skipped:
        return head
    report = combine_reports(kept, skipped, total_s, target, merged_tail[0])
    return Diagnosis(report, head.families, head.angle_signal)


def minimum_segment_samples(recording: Recording, context: GearContext,
                            settings: DiagnosisSettings = DEFAULT_SETTINGS) -> int:
    """Samples a segment needs to pass the resolution check at the record's lowest speed.

    The revolutions :func:`~diagnostics.diagnosis.check_record_length` asks for (the same rule:
    the judgeable families' fractional orders and the healthy grid ``separation_bins`` bins
    apart on a turning carrier, whole orders one apart otherwise), plus
    :data:`EDGE_REVOLUTIONS`, at the lowest speed of ``recording`` (its tachometer or declared
    speed). 0 when the speed cannot be had: the diagnosis of the first segment then says why.
    """
    orders = MemberOrders.of(context.gearset)
    if orders.rotating_carrier:
        fractions = {m: [orders.members[m] % 1.0, (1.0 - orders.members[m] % 1.0) % 1.0]
                     for m in orders.judgeable}
        needed = required_revolutions({"healthy grid": [0.0], **fractions}, period=1.0,
                                      separation_bins=settings.separation_bins
                                      ).whole_revolutions
    else:
        needed = math.ceil(settings.separation_bins - 1e-9)
    try:
        v_min = reference_angle(recording, context, settings).speed_range_hz[0]
    except InputError:
        return 0
    if not (math.isfinite(v_min) and v_min > 0):
        return 0
    return math.ceil((needed + EDGE_REVOLUTIONS) * recording.sample_rate_hz / v_min)


# --------------------------------------------------------------------------------------------
# cutting and joining
# --------------------------------------------------------------------------------------------
def _chain(first: Recording, second: Recording, rest: Iterator[Recording]
           ) -> Iterator[Recording]:
    yield first
    del first
    yield second
    del second
    yield from rest


def _parts(pieces: Iterator[Recording], size: int) -> Iterator[Recording]:
    """The pieces, those longer than ``size`` samples cut into views of ``size`` samples (so
    that a record handed whole is never joined to a copy of itself)."""
    for piece in pieces:
        if piece.n_samples <= size:
            yield piece
        else:
            for first in range(0, piece.n_samples, size):
                yield _view(piece, first, min(first + size, piece.n_samples))
        del piece                       # before the next piece is read


def _view(record: Recording, first: int, stop: int) -> Recording:
    """Samples ``first .. stop - 1`` of a record, as read-only views of its arrays."""
    tach = None if record.tachometer_v is None else _readonly(record.tachometer_v[first:stop])
    forces = {k: _readonly(v[first:stop]) for k, v in record.mesh_forces_n.items()}
    return Recording(record.sample_rate_hz, record.start_time_s + first / record.sample_rate_hz,
                     _readonly(record.acceleration_m_s2[first:stop]), tach, forces,
                     record.scenario, record.ground_truth, record.source, record.format)


def _readonly(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


def _join(parts: list[Recording]) -> Recording:
    """One record of consecutive pieces (the first one itself when there is one)."""
    if len(parts) == 1:
        return parts[0]
    head = parts[0]
    if any(p.sample_rate_hz != head.sample_rate_hz for p in parts):
        raise InputError(f"the pieces of one record have different sample rates "
                         f"({sorted({p.sample_rate_hz for p in parts})} Hz): give the pieces "
                         "of one recording", head.source)

    def joined(arrays: list[np.ndarray | None]) -> np.ndarray | None:
        if any(a is None for a in arrays):
            return None
        out = np.concatenate(arrays)
        out.flags.writeable = False
        return out

    accel = joined([p.acceleration_m_s2 for p in parts])
    tach = joined([p.tachometer_v for p in parts])
    keys = set(head.mesh_forces_n).intersection(*(p.mesh_forces_n for p in parts[1:]))
    forces = {k: joined([p.mesh_forces_n[k] for p in parts]) for k in sorted(keys)}
    return Recording(head.sample_rate_hz, head.start_time_s, accel, tach, forces,
                     head.scenario, head.ground_truth, head.source, head.format)


def _groups(parts: Iterator[Recording], target: int, min_samples: int,
            merged_tail: list[bool]) -> Iterator[Recording]:
    """Segments of ``target`` samples (views where a part is cut, a copy only where parts are
    joined); the rest at the end is a segment of its own when it holds ``min_samples``, else it
    joins the one before it (``merged_tail[0]`` then set). One segment is held back until the
    next is formed, so that a short rest can still join it."""
    buffer: list[Recording] = []
    count = 0
    ready: Recording | None = None
    for part in parts:
        while count + part.n_samples >= target:
            need = target - count
            if need < part.n_samples:   # a view of what fills the segment, the rest kept
                buffer.append(_view(part, 0, need))
                part = _view(part, need, part.n_samples)
            else:
                buffer.append(part)
                part = None
            group = _join(buffer)
            buffer, count = [], 0
            if ready is not None:
                yield ready
            ready = group
            del group
            if part is None:
                break
        if part is not None:
            buffer.append(part)
            count += part.n_samples
        del part
    if buffer:
        rest = _join(buffer)
        buffer = []
        if ready is None or rest.n_samples >= min_samples:
            if ready is not None:
                yield ready
            ready = rest
        else:
            ready = _join([ready, rest])
            merged_tail[0] = True
        del rest
    if ready is not None:
        yield ready


# --------------------------------------------------------------------------------------------
# combination: one rule per field of the report model
# --------------------------------------------------------------------------------------------
@dataclass
class _Combination:
    """What the combination knows of the whole record: its segments (those diagnosed), the
    warnings of those left out, its length (s), the segments' length (samples) and whether a
    short last stretch joined the last segment."""

    segments: list[_Segment]
    skipped: list[str]
    duration_s: float
    segment_samples: int
    merged_tail: bool

    @functools.cached_property
    def vote(self) -> _Vote:
        return _vote(self)


@dataclass(frozen=True)
class Group:
    """The objects combined into one, field by field: one per segment that has one.

    ``items[representative]`` is the object whose values "the strongest segment's" rules take.
    """

    items: tuple[Any, ...]
    segments: tuple[_Segment, ...]
    whole: _Combination
    representative: int = 0

    def part(self, name: str) -> Group:
        """The same segments' values of field ``name``."""
        return Group(tuple(getattr(i, name) for i in self.items), self.segments, self.whole,
                     self.representative)


#: A rule's function: the field's values in the group's segments, the group, and the fields of
#: the combined object set so far (the rules run in their table's order).
Combine = Callable[[list[Any], Group, dict[str, Any]], Any]


@dataclass(frozen=True)
class Rule:
    """How one field of the combined report is had from the segments' values of it.

    ``text`` is the rule in words (docs/diagnostics.md, "Long records", lists it). ``nested``:
    the model whose own rules combine the field's value (or each of its elements) field by
    field; ``whole``: a value holding models is taken as it is (identical in every segment, or
    one segment's), so that its fields need no rules of their own.
    """

    text: str
    combine: Combine
    nested: type[BaseModel] | None = None
    whole: bool = False


def combine_fields(model: type[BaseModel], group: Group) -> BaseModel:
    """One ``model`` of the group's objects, every field by its rule in :data:`RULES`."""
    done: dict[str, Any] = {}
    for name, rule in RULES[model].items():
        done[name] = rule.combine([getattr(i, name) for i in group.items], group, done)
    return model(**done)


def _same(values: list[Any], group: Group, done: dict[str, Any]) -> Any:
    if any(v != values[0] for v in values[1:]):
        raise ValueError(f"a value that must be identical in every segment differs between "
                         f"them ({values}): the segments are not of one record")
    return values[0]


SAME = Rule("identical in every segment (checked): that value", _same, whole=True)
STRONGEST = Rule("the strongest segment's (highest line SNR, among those naming the planet "
                 "chosen)", lambda v, g, d: v[g.representative], whole=True)


def summed(digits: int) -> Rule:
    return Rule(f"summed over the segments ({digits} decimals)",
                lambda v, g, d: round(float(sum(v)), digits))


def median_of(digits: int | None = None, integer: bool = False) -> Rule:
    """The median of the segments' values that are not None (None when all are)."""
    def combine(values: list[Any], group: Group, done: dict[str, Any]) -> Any:
        given = [x for x in values if x is not None]
        if not given:
            return None
        mid = float(statistics.median(given))
        return int(round(mid)) if integer else mid if digits is None else round(mid, digits)
    what = ", rounded to a whole number" if integer else (
        f" ({digits} decimals)" if digits is not None else "")
    return Rule(f"median over the segments that give one{what}", combine)


def keyed(model: type[BaseModel], key: Callable[[Any], Any], text: str) -> Rule:
    """A tuple of ``model``: the segments' elements grouped by ``key`` (in order of first
    appearance), each group combined field by field."""
    def combine(values: list[Any], group: Group, done: dict[str, Any]) -> tuple:
        where: dict[Any, list[tuple[Any, _Segment]]] = defaultdict(list)
        for elements, seg in zip(values, group.segments, strict=True):
            for e in elements:
                where[key(e)].append((e, seg))
        return tuple(combine_fields(model, Group(tuple(e for e, _ in hits),
                                                 tuple(s for _, s in hits), group.whole))
                     for hits in where.values())
    return Rule(text, combine, nested=model)


def _baseline(values: list[Any], group: Group, done: dict[str, Any]) -> Any:
    compared = [i for i, v in enumerate(values) if v is not None]
    if not compared:
        return None
    part = group.part("baseline")
    return combine_fields(BaselineComparison, Group(
        tuple(part.items[i] for i in compared), tuple(part.segments[i] for i in compared),
        part.whole, 0))


def fieldwise(model: type[BaseModel], name: str) -> Rule:
    return Rule(f"combined field by field ({model.__name__} rules)",
                lambda v, g, d: combine_fields(model, g.part(name)), nested=model)


def _each_text(values: list[Any], group: Group, done: dict[str, Any]) -> str:
    """The segments' text when all of them give it, else each distinct one prefixed with the
    segments it came from."""
    return "; ".join(_once(values, group.segments, len(group.whole.segments)))


def _once(texts: Iterable[str], segments: Iterable[_Segment], k_total: int) -> list[str]:
    where: dict[str, list[int]] = defaultdict(list)
    for text, seg in zip(texts, segments, strict=True):
        where[text].append(seg.number)
    return [text if len(numbers) == k_total else f"{_numbers(numbers, True)}: {text}"
            for text, numbers in where.items()]


def _each_once(field: str) -> Combine:
    """Each distinct message of the segments' ``field`` once, with the segments it came from."""
    def combine(values: list[Any], group: Group, done: dict[str, Any]) -> list[str]:
        pairs = [(text, seg) for texts, seg in zip(values, group.segments, strict=True)
                 for text in texts]
        return _once((t for t, _ in pairs), (s for _, s in pairs), len(group.segments))
    return combine


def _mean_speed(values: list[Any], group: Group, done: dict[str, Any]) -> float | None:
    """Revolutions over the time they took, as a single record's mean speed: the segments'
    speeds weighted harmonically by their revolutions."""
    pairs = [(s.report.record.revolutions, v) for v, s in zip(values, group.segments,
                                                             strict=True) if v]
    if not pairs:
        return None
    return round(sum(r for r, _ in pairs) / sum(r / v for r, v in pairs), 6)


def _speed_method(values: list[Any], group: Group, done: dict[str, Any]) -> str | None:
    if all(v == values[0] for v in values):
        return values[0]
    where: dict[str | None, list[int]] = defaultdict(list)
    for v, seg in zip(values, group.segments, strict=True):
        where[v].append(seg.number)
    return "; ".join(f"{v} ({_numbers(n, True)})" for v, n in where.items())


def _majority(values: list[Any]) -> tuple[Any, bool]:
    """The most common value, and whether more than half of ``values`` are it."""
    value, votes = Counter(values).most_common(1)[0]
    return value, 2 * votes > len(values)


def _planet(values: list[Any], group: Group, done: dict[str, Any]) -> int | None:
    planet, majority = _majority(values)
    return planet if majority else None


def _confidence(values: list[Any], group: Group, done: dict[str, Any]) -> float:
    zeros = [0.0] * (len(group.whole.segments) - len(values))
    return round(float(statistics.median([*values, *zeros])), 4)


def _mode(values: list[Any], group: Group, done: dict[str, Any]) -> Any:
    return Counter(values).most_common(1)[0][0]


def _union(values: list[Any], group: Group, done: dict[str, Any]) -> tuple:
    return tuple(dict.fromkeys(x for v in values for x in v))


def _indicators(values: list[Any], group: Group, done: dict[str, Any]) -> dict[str, float]:
    keys = dict.fromkeys(k for v in values for k in v)
    return {k: float(np.median([v[k] for v in values if k in v])) for k in keys}


def _unjudged(values: list[Any], group: Group, done: dict[str, Any]) -> tuple:
    each = _EACH_UNJUDGED.combine(values, group, done)
    return verdict(done["attributions"], each).unjudged


_EACH_UNJUDGED = keyed(UnjudgedMember, lambda u: u.member, "each member unjudged in a segment")


def _verdict(field: str) -> Rule:
    return Rule("from the combined attributions and unjudged members, by the single record's "
                "function (diagnostics.diagnosis.verdict)",
                lambda v, g, d: getattr(verdict(d["attributions"], d["unjudged"]), field))


#: Every field of the report model and of the models it combines field by field, with its rule
#: (docs/diagnostics.md, "Long records"). A field without a rule is an error at import.
RULES: dict[type[BaseModel], dict[str, Rule]] = {
    DiagnosisReport: {
        "record": fieldwise(RecordSummary, "record"),
        "orders": SAME,
        "attributions": Rule(
            "the majority rule: a member (and method) attributed in more than K/2 of the K "
            "segments, combined field by field (Attribution rules) over the segments that "
            "found it; ranked as a single record's (diagnostics.diagnosis.rank_attributions)",
            lambda v, g, d: rank_attributions(g.whole.vote.attributions), nested=Attribution),
        "ambiguities": Rule(
            "a member attributed in some segments but not most (found in k of K segments "
            "only, with their numbers and time spans), one whose segments name different "
            "planets, then each segment's own once, prefixed with its segments unless all "
            "gave it",
            lambda v, g, d: (*g.whole.vote.ambiguities, *_each_once("ambiguities")(v, g, d))),
        "warnings": Rule(
            "\"diagnosed in K segments of about ... s\", the found-in-k-of-K notes, the "
            "segments left out, then each segment's own once, prefixed with its segments "
            "unless all gave it",
            lambda v, g, d: (_segments_note(g.whole), *g.whole.vote.notes, *g.whole.skipped,
                             *_each_once("warnings")(v, g, d))),
        "indicators": Rule("each indicator the median over the segments that give it",
                           _indicators),
        "families": keyed(FamilySummary, lambda f: f.member,
                           "each member's, combined field by field (FamilySummary rules) over "
                           "the segments that list it"),
        "unjudged": Rule(
            "each member unjudged in any segment (a segment that cannot judge a member leaves "
            "the record's verdict on it open), combined field by field (UnjudgedMember "
            "rules), less the attributed ones (diagnostics.diagnosis.verdict)",
            _unjudged, nested=UnjudgedMember),
        "healthy": _verdict("healthy"),
        "judged_members": _verdict("judged_members"),
        "healthy_qualification": _verdict("healthy_qualification"),
        "baseline": Rule(
            "null when no segment was compared with a baseline, else combined field by field "
            "(BaselineComparison rules) over the segments that were (each segment is compared "
            "with the same baseline record)", _baseline, nested=BaselineComparison),
        "known_lines": keyed(KnownLineSummary, lambda k: (k.label, k.source),
                              "each line (label and source), combined field by field "
                              "(KnownLineSummary rules) over the segments that list it"),
    },
    BaselineComparison: {
        "gain_ratio": median_of(),
        "gain_phase_deg": median_of(),
        "slope_per_order": median_of(),
        "speed_ratio": median_of(),
        "lines_compared": SAME,
        "relative_change": median_of(),
        "changed_lines": median_of(integer=True),
        "phase_compared": SAME,
    },
    RecordSummary: {
        "format": SAME,
        "sample_rate_hz": SAME,
        "duration_s": Rule("the record's length: every segment's duration summed, those left "
                           "out included", lambda v, g, d: g.whole.duration_s),
        "carrier_revolutions": summed(3),
        "speed_source": Rule("tachometer when every segment's is, else declared",
                             lambda v, g, d: "tachometer" if set(v) == {"tachometer"}
                             else "declared"),
        "reference_shaft": SAME,
        "revolutions": summed(3),
        "source": SAME,
        "speed_hz": Rule("the record's mean speed: the segments' revolutions summed over the "
                         "time they took (their speeds weighted harmonically by revolutions; "
                         "6 decimals)", _mean_speed),
        "speed_method": Rule("the segments' method when all agree, else each method with its "
                             "segments (\"tachometer (segments 1, 2); declared (segment 3)\")",
                             _speed_method),
    },
    Attribution: {
        "source": SAME,
        "planet": Rule("the planet named by more than half of the segments that found the "
                       "member, else null (an ambiguity names the segments' planets)", _planet),
        "confidence": Rule("median over all K segments, 0 where the member was not "
                           "attributed (4 decimals)", _confidence),
        "modulation": STRONGEST,
        "evidence": STRONGEST,
        "planet_shares": STRONGEST,
        "fm_fraction": STRONGEST,
        "method": SAME,
        "coincides_with": STRONGEST,
        "decided_by": STRONGEST,
        "score_log10_p_noise": STRONGEST,
        "unexplained_margin_db": STRONGEST,
    },
    FamilySummary: {
        "member": SAME,
        "order": SAME,
        "lines_tested": median_of(integer=True),
        "lines_significant": median_of(integer=True),
        "energy_ratio": median_of(),
        "strongest_snr_db": median_of(2),
        "judgeable": Rule("judgeable only when judgeable in every segment that lists it",
                          lambda v, g, d: all(v)),
        "detection_rule": Rule("the value of most segments (null counts; a tie: the earliest "
                               "segment's)", _mode),
    },
    UnjudgedMember: {
        "member": SAME,
        "reason": Rule("the segments' reason when all K give it, else each distinct reason "
                       "prefixed with its segments", _each_text),
    },
    KnownLineSummary: {
        "order": median_of(6),
        "label": SAME,
        "source": SAME,
        "amplitude": median_of(),
        "snr_db": median_of(),
        "explains": Rule("every candidate any segment's line explains, in order of first "
                         "appearance", _union),
    },
}


def _models_in(annotation: Any) -> set[type[BaseModel]]:
    """The pydantic models a field's annotation holds (in a tuple, an optional...)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return {annotation}
    return set().union(*(_models_in(a) for a in get_args(annotation)))


def missing_rules(model: type[BaseModel] = DiagnosisReport,
                  rules: dict[type[BaseModel], dict[str, Rule]] | None = None) -> list[str]:
    """The fields of ``model``, and of the models its rules combine field by field, that have
    no rule in ``rules`` (default :data:`RULES`), and rules of no field: ``Model.field`` each.

    A field that holds models needs a rule that combines them field by field (``nested``) or
    takes them whole (``whole``).
    """
    rules = RULES if rules is None else rules
    problems: list[str] = []
    seen: set[type[BaseModel]] = set()

    def walk(m: type[BaseModel]) -> None:
        if m in seen:
            return
        seen.add(m)
        table = rules.get(m, {})
        for name, field in m.model_fields.items():
            rule = table.get(name)
            if rule is None:
                problems.append(f"{m.__name__}.{name}")
            elif rule.nested is not None:
                if rule.nested not in _models_in(field.annotation):
                    problems.append(f"{m.__name__}.{name} (its rule combines a "
                                    f"{rule.nested.__name__}, which the field does not hold)")
                walk(rule.nested)
            elif _models_in(field.annotation) and not rule.whole:
                problems.append(f"{m.__name__}.{name} (holds a model: its rule must combine "
                                "it field by field or take it whole)")
        problems.extend(f"{m.__name__}.{name} (a rule of no field)" for name in table
                        if name not in m.model_fields)

    walk(model)
    return problems


if _missing := missing_rules():
    raise TypeError("fields of the report without a rule for combining a long record's "
                    f"segments: {', '.join(_missing)}; give each a Rule in "
                    "diagnostics.segmented.RULES (and a row in docs/diagnostics.md, \"Long "
                    "records\")")


def combine_reports(segments: list[_Segment], skipped: list[str], duration_s: float,
                    segment_samples: int, merged_tail: bool) -> DiagnosisReport:
    """One report of the segments' reports, every field by its rule in :data:`RULES`.

    ``skipped`` are the warnings of segments left out, ``duration_s`` the whole record's length
    (s), ``segment_samples`` the segments' length and ``merged_tail`` whether a short last
    stretch joined the last segment (both for the note that opens the warnings).
    """
    whole = _Combination(segments, skipped, duration_s, segment_samples, merged_tail)
    return combine_fields(DiagnosisReport, Group(tuple(s.report for s in segments),
                                                 tuple(segments), whole))


@dataclass(frozen=True)
class _Vote:
    """The majority rule's attributions, and its ambiguities and notes."""

    attributions: tuple[Attribution, ...]
    ambiguities: tuple[str, ...]
    notes: tuple[str, ...]


def _vote(whole: _Combination) -> _Vote:
    """Attributions of a majority of the segments; ambiguities and notes of the rest."""
    segments = whole.segments
    k_total = len(segments)
    found: dict[tuple[str, str], list[tuple[_Segment, Attribution]]] = defaultdict(list)
    for seg in segments:
        for a in seg.report.attributions:
            found[(a.source, a.method)].append((seg, a))
    attributions, ambiguities, notes = [], [], []
    for (source, method), hits in found.items():
        numbers = [s.number for s, _ in hits]
        label = f"{source} run-out" + (" (against the baseline)" if method != "sideband-family"
                                       else "")
        if 2 * len(hits) <= k_total:
            ambiguities.append(
                f"a {label} is found in {len(hits)} of {k_total} segments only "
                f"({_numbers(numbers)}: {_spans([s for s, _ in hits])}), not in most: not "
                "attributed; a fault that comes and goes with the load, or a chance detection "
                "- compare a repeated record")
            continue
        planets = [a.planet for _, a in hits]
        planet, majority = _majority(planets)
        if not majority:
            ambiguities.append(
                f"the {label} is found in {len(hits)} of {k_total} segments but they name "
                "different planets: " + "; ".join(
                    f"{'no planet' if p is None else f'planet {p}'} in segments "
                    f"{_numbers([s.number for s, a in hits if a.planet == p])}"
                    for p in sorted(set(planets), key=lambda p: (p is None, p or 0))))
        pool = [i for i, (_, a) in enumerate(hits) if not majority or a.planet == planet]
        strongest = max(pool, key=lambda i: max((e.snr_db for e in hits[i][1].evidence),
                                                default=-math.inf))
        attributions.append(combine_fields(Attribution, Group(
            tuple(a for _, a in hits), tuple(s for s, _ in hits), whole, strongest)))
        planet = planet if majority else None
        name = label if planet is None or source != "planet" else f"planet {planet} run-out"
        notes.append(f"{name} found in {len(hits)} of {k_total} segments ({_numbers(numbers)}); "
                     "its confidence is the median over the segments, its evidence that of "
                     "the strongest")
    return _Vote(tuple(attributions), tuple(ambiguities), tuple(notes))


def _segments_note(whole: _Combination) -> str:
    fs = whole.segments[0].report.record.sample_rate_hz
    text = (f"diagnosed in {len(whole.segments)} segments of about "
            f"{whole.segment_samples / fs:.1f} s ({whole.segment_samples} samples, "
            "DiagnosisSettings.max_segment_samples or the resolution's minimum): the order "
            "resolution is a segment's, and a member is attributed when most segments find it")
    if whole.merged_tail:
        text += "; the short last stretch was joined to the last segment"
    return text


def _numbers(numbers: list[int], prefix: bool = False) -> str:
    text = ", ".join(str(n) for n in numbers)
    if not prefix:
        return text
    return ("segment " if len(numbers) == 1 else "segments ") + text


def _span(start_s: float, duration_s: float) -> str:
    return f"{start_s:.1f}-{start_s + duration_s:.1f} s"


def _spans(segments: list[_Segment]) -> str:
    return ", ".join(_span(s.start_s, s.duration_s) for s in segments)
