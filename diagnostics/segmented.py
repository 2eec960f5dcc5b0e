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

Combination (the *majority rule*). With ``K`` segments diagnosed:

* a member attributed in ``k > K / 2`` segments is attributed, with the median confidence over
  the ``K`` segments (0 where it was not attributed), and the evidence, modulation and planet
  shares of its strongest segment (the highest line SNR) among those naming the planet most of
  them name (no planet, with an ambiguity, when no planet has a majority of its ``k``); a
  warning says "found in k of K segments";
* a member attributed in some segments but not a majority is not attributed: an ambiguity names
  the segments;
* the segments' warnings and ambiguities are kept once each, with the segments they came from;
* indicators and family figures are the medians over the segments; the record summary is the
  whole record's (its duration, the revolutions of all segments summed).

A segment after the first that cannot be diagnosed (a dead stretch: a constant channel, a
tachometer that stops) is left out with a warning naming it; errors of the first segment are
raised as :func:`~diagnostics.diagnosis.diagnose` raises them.
"""

from __future__ import annotations

import math
import statistics
from collections import Counter, defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from diagnostics.attribution.families import MemberOrders
from diagnostics.diagnosis import Diagnosis, GearContext, diagnose, reference_angle
from diagnostics.errors import InputError, InsufficientDataError
from diagnostics.orders.order_spectrum import required_revolutions
from diagnostics.recordings.recording import Recording
from diagnostics.report import Attribution, DiagnosisReport, FamilySummary, RecordSummary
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
# combination
# --------------------------------------------------------------------------------------------
def combine_reports(segments: list[_Segment], skipped: list[str], duration_s: float,
                    segment_samples: int, merged_tail: bool) -> DiagnosisReport:
    """One report of the segments' reports by the majority rule (module docstring).

    ``skipped`` are the warnings of segments left out, ``duration_s`` the whole record's length
    (s), ``segment_samples`` the segments' length and ``merged_tail`` whether a short last
    stretch joined the last segment (both for the note that opens the warnings).
    """
    first = segments[0].report
    attributions, ambiguities, notes = _vote(segments)
    warnings = [_segments_note(segments, segment_samples, merged_tail, first), *notes,
                *skipped, *_each_once(segments, "warnings")]
    ambiguities.extend(_each_once(segments, "ambiguities"))
    reports = [s.report for s in segments]
    revs = round(sum(r.record.revolutions for r in reports), 3)
    speed_sources = {r.record.speed_source for r in reports}
    record = RecordSummary(
        format=first.record.format, sample_rate_hz=first.record.sample_rate_hz,
        duration_s=duration_s,
        carrier_revolutions=revs if first.record.carrier_revolutions else 0.0,
        speed_source="tachometer" if speed_sources == {"tachometer"} else "declared",
        reference_shaft=first.record.reference_shaft, revolutions=revs,
        source=first.record.source)
    keys = list(dict.fromkeys(k for r in reports for k in r.indicators))
    indicators = {k: float(np.median([r.indicators[k] for r in reports if k in r.indicators]))
                  for k in keys}
    ranked = sorted(attributions, key=lambda a: (a.confidence, max(
        (e.snr_db for e in a.evidence), default=-math.inf)), reverse=True)
    return DiagnosisReport(record=record, orders=first.orders, attributions=tuple(ranked),
                           ambiguities=tuple(ambiguities), warnings=tuple(warnings),
                           indicators=indicators, families=_families(reports),
                           healthy=not ranked)


def _vote(segments: list[_Segment]) -> tuple[list[Attribution], list[str], list[str]]:
    """Attributions of a majority of the segments; ambiguities and notes of the rest."""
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
        confidences = [a.confidence for _, a in hits] + [0.0] * (k_total - len(hits))
        planets = Counter(a.planet for _, a in hits)
        planet, votes = planets.most_common(1)[0]
        if 2 * votes <= len(hits):
            planet = None
            ambiguities.append(
                f"the {label} is found in {len(hits)} of {k_total} segments but they name "
                "different planets: " + "; ".join(
                    f"{'no planet' if p is None else f'planet {p}'} in segments "
                    f"{_numbers([s.number for s, a in hits if a.planet == p])}"
                    for p in sorted(planets, key=lambda p: (p is None, p or 0))))
            pool = hits
        else:
            pool = [(s, a) for s, a in hits if a.planet == planet]
        _, strongest = max(pool, key=lambda h: max((e.snr_db for e in h[1].evidence),
                                                   default=-math.inf))
        attributions.append(strongest.model_copy(update={
            "planet": planet, "confidence": round(float(statistics.median(confidences)), 4)}))
        name = label if planet is None or source != "planet" else f"planet {planet} run-out"
        notes.append(f"{name} found in {len(hits)} of {k_total} segments ({_numbers(numbers)}); "
                     "its confidence is the median over the segments, its evidence that of "
                     "the strongest")
    return attributions, ambiguities, notes


def _each_once(segments: list[_Segment], field: str) -> list[str]:
    """Each distinct message of the segments once, with the segments it came from."""
    where: dict[str, list[int]] = defaultdict(list)
    for seg in segments:
        for text in getattr(seg.report, field):
            where[text].append(seg.number)
    k_total = len(segments)
    return [text if len(numbers) == k_total else f"{_numbers(numbers, True)}: {text}"
            for text, numbers in where.items()]


def _families(reports: list[DiagnosisReport]) -> tuple[FamilySummary, ...]:
    """Each member's family figures, the medians over the segments."""
    out = []
    for i, fam in enumerate(reports[0].families):
        same = [r.families[i] for r in reports if len(r.families) > i
                and r.families[i].member == fam.member]
        snrs = [f.strongest_snr_db for f in same if f.strongest_snr_db is not None]
        out.append(fam.model_copy(update={
            "lines_tested": int(round(statistics.median(f.lines_tested for f in same))),
            "lines_significant": int(round(statistics.median(f.lines_significant
                                                             for f in same))),
            "energy_ratio": float(statistics.median(f.energy_ratio for f in same)),
            "strongest_snr_db": round(float(statistics.median(snrs)), 2) if snrs else None}))
    return tuple(out)


def _segments_note(segments: list[_Segment], segment_samples: int, merged_tail: bool,
                   first: DiagnosisReport) -> str:
    fs = first.record.sample_rate_hz
    text = (f"diagnosed in {len(segments)} segments of about {segment_samples / fs:.1f} s "
            f"({segment_samples} samples, DiagnosisSettings.max_segment_samples or the "
            "resolution's minimum): the order resolution is a segment's, and a member is "
            "attributed when most segments find it")
    if merged_tail:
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
