"""From one accelerometer record (and its gear set) to a diagnosis report, in named stages.

Stages (each returns a typed result; every threshold is a field of
:class:`~diagnostics.settings.DiagnosisSettings`):

1. :func:`reference_angle`: the reference shaft's angle, from the tachometer (on whichever
   member it sits) or, when there is none or it is unusable, the declared speed
   (:func:`~diagnostics.orders.tachometer.resolve_shaft_angle`, the one fallback); the
   tachometer checked against the declared speed (:func:`check_tachometer_speed`), a declared
   speed refined and tracked from the mesh lines (:func:`speed_from_the_mesh`), and the declared
   mesh frequency against the measured speed (:func:`check_mesh_order`).
2. :func:`track_orders`: record checks (a constant channel, the sample rate for the mesh order
   and its sidebands) and computed order tracking to the reference shaft's angle, then the
   clipping check: a :class:`TrackedRecord`.
   Then :func:`check_machine`: the declared set's mesh lines must be in the record, or no
   fault is attributed (:mod:`diagnostics.orders.mesh_lines`).
3. :func:`check_record_length`: the revolutions needed to separate the families (the resolution
   check, :func:`~diagnostics.orders.order_spectrum.required_revolutions`): a warning, or a
   refusal that says how long a record would do.
4. :func:`~diagnostics.attribution.families.family_evidence`: every member's sideband family.
5. :func:`attribute`: attributions of the detected families, coincidences handled (with the
   planet-pass windows when a tachometer gives the planets' positions).
6. :func:`~diagnostics.attribution.baseline.judge_held_members`: the held member against a
   baseline record (of the same gear set, showing its mesh lines, at the same speed:
   :func:`check_same_gearbox`, :func:`check_same_speed`), or the statement that it cannot be
   judged.
7. :func:`indicators`: condition indicators of the synchronous average.
8. :func:`assemble_report`: the :class:`~diagnostics.report.DiagnosisReport`, attributions ranked
   (:func:`rank_attributions`) and the verdict fields derived (:func:`verdict`), both shared with
   the combination of a long record's segments (:mod:`diagnostics.segmented`).

The Hann order spectrum serves the plots only (the families are fitted on the DFT of the record):
:attr:`Diagnosis.spectrum` computes it on first use, so a diagnosis that is not plotted does not
pay for it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Annotated, Any, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from diagnostics.attribution.baseline import judge_held_members
from diagnostics.attribution.calibration import calibrated
from diagnostics.attribution.families import (
    FamilyAnalysis,
    FamilyEvidence,
    MemberOrders,
    coinciding,
    family_evidence,
    summarize,
)
from diagnostics.attribution.planet_separation import PlanetView, envelope_analysis
from diagnostics.attribution.verdicts import (
    AttributionResult,
    attribute_families,
    separating_revolutions,
)
from diagnostics.errors import InputError, InsufficientDataError
from diagnostics.kinematics import (
    GearSet,
    Member,
    OperatingPoint,
    TachometerShaft,
    member_speeds,
    tachometer_member,
)
from diagnostics.known_lines import KnownLine, MachineDescription, known_lines
from diagnostics.orders.indicators import condition_indicators
from diagnostics.orders.mesh_lines import (
    MeshLineCheck,
    angle_from_mesh_ridge,
    check_mesh_lines,
    describe_missing,
    speed_from_mesh_lines,
)
from diagnostics.orders.order_spectrum import OrderSpectrum, order_spectrum, required_revolutions
from diagnostics.orders.order_tracking import AngleSignal, order_track
from diagnostics.orders.synchronous_average import synchronous_average
from diagnostics.orders.tachometer import (
    ShaftAngle,
    angle_from_declared_speed,
    resolve_shaft_angle,
)
from diagnostics.recordings.recording import Recording
from diagnostics.report import (
    Attribution,
    BaselineComparison,
    DiagnosisReport,
    KnownLineSummary,
    OrdersUsed,
    RecordSummary,
    Source,
    UnjudgedMember,
)
from diagnostics.settings import DEFAULT_SETTINGS, DiagnosisSettings
from diagnostics.validation import validated

#: The members a report judges, in the order it lists them.
MEMBERS: tuple[Source, ...] = get_args(Source)


@dataclass(frozen=True)
class GearContext:
    """The gear set and operating point a record belongs to, and sensor facts the record lacks."""

    gearset: GearSet
    operating: OperatingPoint | None
    planet1_offset_deg: float = 0.0
    tachometer_member: str | None = None
    pulses_per_revolution: int = 1
    #: The rest of the gearbox: further stages and known lines (``[[stages]]``,
    #: ``[known_lines]``).
    machine: MachineDescription = MachineDescription()

    @property
    def tachometer_locates_planets(self) -> bool:
        """Whether a tachometer pulse marks one carrier position: a once-per-revolution pulse on
        the reference shaft. An input-shaft pulse, or one of several per turn, comes back at
        other carrier angles, so it gives the speed but not where planet 1 is."""
        member = self.tachometer_member or self.gearset.reference_shaft
        return member == self.gearset.reference_shaft and self.pulses_per_revolution == 1


class SensorFacts(BaseModel):
    """What a ``[sensor]`` table tells the diagnosis that a record does not carry.

    The other keys of a scenario's ``[sensor]`` table (sample rate, duration...) describe the
    simulated record and are ignored here. Strict: ``planet1_offset_deg = "30"`` is refused,
    like every value of a scenario, rather than read as a number.
    """

    model_config = ConfigDict(extra="ignore", frozen=True)

    #: Carrier angle from the tachometer pulse to planet 1 entering the transducer's view,
    #: degrees; ``None``: not given here (the record's ground truth, else 0).
    planet1_offset_deg: Annotated[float, Field(strict=True, allow_inf_nan=False)] | None = None
    #: The shaft the tachometer sits on: a member of the set, or ``"input"`` (the driven-in
    #: member) or ``"output"`` (the other turning member); default the reference shaft.
    tachometer_shaft: TachometerShaft | None = None
    #: Pulses the tachometer gives per revolution of its shaft (an encoder: e.g. 60).
    tachometer_pulses_per_revolution: Annotated[int, Field(strict=True, ge=1)] | None = None


class TachometerFacts(BaseModel):
    """Where a record's tachometer sits, from its ground truth (``ground_truth.tachometer``).

    Read from the file's own metadata, so validated like any other input: a member that is
    not one of the gear set's, or a pulse count that is not a whole number, is a bad file.
    """

    model_config = ConfigDict(extra="ignore", frozen=True)

    #: The member the pulse sits on (default: the reference shaft).
    member: Member | None = None
    #: Pulses per revolution of that member.
    pulses_per_revolution: Annotated[int, Field(strict=True, ge=1)] = 1
    #: Carrier angle from the once-per-turn pulse to planet 1 entering the transducer's view
    #: (degrees), as the simulator placed it; ``None`` in older records (0 was simulated).
    planet1_offset_deg: Annotated[float, Field(strict=True, allow_inf_nan=False)] | None = None


def gear_context(recording: Recording, tables: dict[str, Any] | None = None,
                 where: str | None = None) -> GearContext:
    """The gear context from ``[gearset]``/``[operating]`` tables, else from the record's scenario.

    Parameters
    ----------
    recording : Recording
    tables : dict, optional
        A TOML document with ``[gearset]``, ``[operating]`` and optionally ``[sensor]``
        (``planet1_offset_deg``, ``tachometer_shaft``, ``tachometer_pulses_per_revolution``)
        tables; a scenario works. A ``[sensor]`` key not given is read from the record's
        ``ground_truth.tachometer`` (a simulated record's ``member``,
        ``pulses_per_revolution``, ``planet1_offset_deg``), else its default.
    where : str, optional
        Where the tables come from (a file name), for the messages.

    Raises
    ------
    InputError
        Neither gives a ``[gearset]`` table (``supply="gearset"``), a table's key is invalid
        (named with its table, after ``where``), or the record's ground truth places its
        tachometer on no member (named after the record's source).
    """
    data = tables if tables is not None else recording.scenario
    if not data or "gearset" not in data:
        raise InputError("the recording carries no gear set: give a [gearset] table and an "
                         "[operating] table (a scenario file has both)", where, supply="gearset")
    gs = validated(GearSet, data["gearset"], ".".join(p for p in (where, "gearset") if p))
    op = None
    if data.get("operating"):
        op = validated(OperatingPoint, data["operating"],
                       ".".join(p for p in (where, "operating") if p))
    sensor = validated(SensorFacts, data.get("sensor") or {},
                       ".".join(p for p in (where, "sensor") if p))
    truth = recording.ground_truth or {}
    tacho = validated(TachometerFacts, truth.get("tachometer") or {},
                      ".".join(p for p in (recording.source, "ground_truth.tachometer") if p))
    # What the user declares in [sensor] wins over what the record's metadata says.
    member = tacho.member
    if sensor.tachometer_shaft is not None:
        member = tachometer_member(gs, sensor.tachometer_shaft,
                                   ".".join(p for p in (where, "sensor", "tachometer_shaft") if p))
    ppr = tacho.pulses_per_revolution
    if sensor.tachometer_pulses_per_revolution is not None:
        ppr = sensor.tachometer_pulses_per_revolution
    offset = next((v for v in (sensor.planet1_offset_deg, tacho.planet1_offset_deg)
                   if v is not None), 0.0)
    machine = validated(MachineDescription,
                        {k: data[k] for k in ("stages", "known_lines") if k in data}, where)
    return GearContext(gs, op, offset, member, ppr, machine)


@dataclass(frozen=True)
class Diagnosis:
    """The report and what it was computed from (for plots and the web page)."""

    report: DiagnosisReport
    families: dict[str, FamilyEvidence]
    angle_signal: AngleSignal

    @functools.cached_property
    def spectrum(self) -> OrderSpectrum:
        """Hann order spectrum of the angle-domain record (peak amplitudes, zero-padded twice).

        Computed on first access (it is only needed for plots) and kept.
        """
        return order_spectrum(self.angle_signal, window="hann", zero_pad=2, remove_mean=True)


@dataclass(frozen=True)
class TrackedRecord:
    """A record order-tracked to its reference shaft's angle, with what the checks found.

    Attributes
    ----------
    signal : AngleSignal
        The angle-domain record, whole revolutions.
    speed_source : {"tachometer", "declared"}
    warnings : tuple of str
        Tachometer irregularities, the speed fallback, clipping.
    """

    signal: AngleSignal
    speed_source: str
    warnings: tuple[str, ...]
    #: The reference shaft's mean speed over the record (rev/s).
    mean_speed_hz: float = math.nan
    #: How the speed was obtained: "tachometer", "declared", "refined from the mesh lines",
    #: "tracked from the mesh line of order ...".
    speed_method: str = ""
    #: RMS residual error of the angle (rad of the reference shaft; 0: not known), which spreads
    #: strong lines over their neighbours (:func:`~diagnostics.attribution.families.
    #: spreading_power`).
    angle_error_rms_rad: float = 0.0


# --------------------------------------------------------------------------------------------
# the pipeline
# --------------------------------------------------------------------------------------------
def diagnose(recording: Recording, context: GearContext, baseline: Recording | None = None,
             baseline_context: GearContext | None = None, *,
             settings: DiagnosisSettings | None = None) -> Diagnosis:
    """Diagnose a record: which member runs out, how sure, on what evidence.

    Parameters
    ----------
    recording : Recording
        The accelerometer record (with a tachometer channel when there is one).
    context : GearContext
        Gear set and operating point (:func:`gear_context`).
    baseline : Recording, optional
        A healthy record of the same gearbox at the same operating point: needed to judge a
        run-out of the held member.
    baseline_context : GearContext, optional
        The baseline's context (default: ``context``).
    settings : DiagnosisSettings, optional
        The thresholds (default: :data:`~diagnostics.settings.DEFAULT_SETTINGS`).

    Returns
    -------
    Diagnosis

    Raises
    ------
    InsufficientDataError
        A constant record, too coarse a sample rate, a record far too short for the order
        resolution, or one that does not show the declared set's mesh lines
        (:func:`check_machine`); the message names the record's source.
    InputError
        No speed information, or a record the analysis cannot use (named by its source); a
        tachometer or a measured speed that contradicts the declared facts
        (:func:`check_tachometer_speed`, :func:`check_mesh_order`); a baseline of another
        gear set, speed or gearbox (named by the baseline's source).
    """
    settings = DEFAULT_SETTINGS if settings is None else settings
    orders = MemberOrders.of(context.gearset)
    with _naming(recording.source):
        tracked = analyse_record(recording, context, settings)
        # Too short a record is refused as such before its mesh lines are looked for: one or two
        # revolutions cannot resolve them, and a "no mesh line" message would blame the facts.
        length_warnings = check_record_length(tracked, orders, recording.source, settings)
        # The families as this record resolves them: coinciding or unresolved from the grid.
        orders = orders.in_record(tracked.signal.revolutions, settings)
        known = machine_lines(tracked, context)
        check_machine(tracked, context.gearset, recording.source, settings, recording, known)
        warnings = [*tracked.warnings, *length_warnings]
        analysis = family_evidence(tracked.signal, orders, settings, known,
                                   angle_error_rms_rad=tracked.angle_error_rms_rad)
        found = attribute(analysis, tracked, context, settings)
    base_tracked, base_analysis = None, None
    if baseline is not None:
        base_context = baseline_context or context
        check_same_gearbox(context, base_context, baseline.source)
        with _naming(baseline.source):
            base_tracked = analyse_record(baseline, base_context, settings)
            base_known = machine_lines(base_tracked, base_context)
            try:
                check_machine(base_tracked, base_context.gearset, baseline.source, settings,
                              baseline, base_known)
            except InsufficientDataError as exc:
                raise InputError(f"the baseline does not show the record's gearbox: "
                                 f"{exc.reason}; a baseline must be a healthy record of the "
                                 "same gearbox at the same operating point",
                                 baseline.source) from exc
            check_same_speed(tracked, base_tracked, settings, baseline.source)
            if orders.held:
                base_analysis = family_evidence(
                    base_tracked.signal, orders, settings, base_known,
                    angle_error_rms_rad=base_tracked.angle_error_rms_rad)
        warnings.extend(f"baseline: {n}" for n in base_tracked.warnings)
    use_phase = base_tracked is not None and context.tachometer_locates_planets and \
        (baseline_context or context).tachometer_locates_planets and \
        tracked.speed_source == base_tracked.speed_source == "tachometer"
    # Without a carrier-locked pulse on both, both records are still resampled on one shaft's
    # angle (a tachometer's or the mesh line's): their carrier angles differ by an offset, fitted.
    speed_ratio = None if base_tracked is None else tracked.mean_speed_hz / base_tracked.mean_speed_hz
    held = judge_held_members(analysis, base_analysis, use_phase, settings, speed_ratio=speed_ratio,
                              common_angle=base_tracked is not None)
    warnings.extend(held.warnings)
    with _naming(recording.source):
        values = indicators(tracked, base_tracked, context.gearset)
    report = assemble_report(recording, tracked, context.gearset, analysis,
                             [*found.attributions, *held.attributions],
                             [*found.ambiguities, *held.ambiguities], warnings, values,
                             [*found.unjudged, *held.unjudged], held.comparison)
    return Diagnosis(report, analysis.families, tracked.signal)


def machine_lines(tracked: TrackedRecord, context: GearContext) -> tuple[KnownLine, ...]:
    """The known lines of the rest of the machine in the record's orders (none declared: ())."""
    if not context.machine.declares_lines:
        return ()
    return known_lines(context.machine, context.gearset, tracked.signal.speed_range_hz,
                       tracked.signal.max_order)


@contextmanager
def _naming(source: str | None) -> Iterator[None]:
    """Errors about a record name it: an :class:`InputError` without a ``where`` gets the
    record's source (its file), so that one message says which of two records is at fault."""
    try:
        yield
    except InputError as exc:
        if exc.where is not None or source is None:
            raise
        raise type(exc)(exc.reason, source, supply=exc.supply) from exc


def analyse_record(recording: Recording, context: GearContext,
                   settings: DiagnosisSettings = DEFAULT_SETTINGS) -> TrackedRecord:
    """Stages 1-2 of one record: its reference angle, the checks and the order tracking."""
    return track_orders(recording, reference_angle(recording, context, settings),
                        context.gearset, settings)


def reference_angle(recording: Recording, context: GearContext,
                    settings: DiagnosisSettings = DEFAULT_SETTINGS) -> ShaftAngle:
    """Stage 1: the angle of the reference shaft (the carrier, or the input when it is held).

    The tachometer gives the angle of the member it sits on (``context.tachometer_member``,
    default the reference shaft), scaled to the reference shaft by the gear train's speed ratio.
    Without one, or when it is unusable, the declared speed (``[operating]``) gives a constant
    speed, with the reason in the angle's ``warnings``.

    Raises
    ------
    InputError
        No tachometer and no declared speed (``supply="gearset"``), or an unusable tachometer
        and no declared speed.
    """
    gs = context.gearset
    reference = gs.reference_shaft
    member = context.tachometer_member or reference
    declared = None
    if context.operating is not None:
        declared = abs(getattr(member_speeds(gs, context.operating), f"{reference}_hz"))
    angle = resolve_shaft_angle(
        recording.n_samples, recording.sample_rate_hz, tachometer=recording.tachometer_v,
        speed_hz=declared, pulses_per_revolution=context.pulses_per_revolution,
        t0=recording.start_time_s, hysteresis=settings.tachometer_hysteresis,
        knot_revolutions=settings.speed_knot_revolutions, spike_ratio=settings.pulse_spike_ratio,
        fill_tolerance=settings.pulse_fill_tolerance)
    if angle.source == "tachometer":
        note = check_tachometer_speed(angle.mean_speed_hz, context, settings)
        if note:
            angle = angle.with_warning(note)
    elif declared is not None and settings.speed_search_fraction > 0:
        angle = speed_from_the_mesh(recording, gs, declared, angle, settings)
    if angle.source == "tachometer" and member != reference:
        ratios = gs.speed_ratios()
        angle = angle.scaled(abs(ratios[reference] / ratios[member]))
    if angle.source == "tachometer" or angle.method not in (None, "declared"):
        check_mesh_order(angle.mean_speed_hz, context)
    return angle


def check_mesh_order(measured_hz: float, context: GearContext) -> None:
    """The declared mesh frequency against the measured speed: the mesh order the record has.

    With ``operating.mesh_frequency_hz`` declared and the reference shaft's speed measured (a
    tachometer, or the mesh lines' pattern), ``f_m / v`` is the record's mesh order. When it is
    a whole number other than the declared set's ``H_m`` (within 0.02 orders, which a rounded
    mesh frequency does not hit by chance), the tooth counts contradict the record: the
    families would be read at another machine's orders.

    Raises
    ------
    InputError
        The record's mesh order is another whole number; the message gives it.
    """
    op = context.operating
    if op is None or op.mesh_frequency_hz is None or not measured_hz > 0:
        return
    gs = context.gearset
    h_m = gs.reference_orders().mesh
    order = op.mesh_frequency_hz / measured_hz
    whole = round(order)
    if whole != round(h_m) and abs(order - whole) <= 0.02:
        raise InputError(
            f"the declared gear set contradicts the record: at the measured {measured_hz:.5g} "
            f"rev/s of the {gs.reference_shaft} the declared mesh frequency "
            f"{op.mesh_frequency_hz:g} Hz is mesh order {order:.2f}, while the declared "
            f"{gs.sun_teeth}/{gs.planet_teeth}/{gs.ring_teeth} set's is {h_m:g}: check the tooth "
            f"counts (a set of mesh order {whole} would agree) or the declared mesh frequency")


def speed_from_the_mesh(recording: Recording, gearset: GearSet, declared_hz: float,
                        angle: ShaftAngle,
                        settings: DiagnosisSettings = DEFAULT_SETTINGS) -> ShaftAngle:
    """Stage 1b, without a tachometer: the declared speed refined, and tracked, from the mesh.

    A declared speed is rarely exact (a nameplate, a rounded reading) and never quite constant;
    at order 140 a 0.1 % error moves the mesh line a bin in 7 revolutions. The constant speed
    within ``speed_search_fraction`` of the declared one that puts the expected mesh lines on
    the record's lines is found frame by frame and the angle followed along the strongest
    line's ridge (:func:`~diagnostics.orders.mesh_lines.angle_from_mesh_ridge`, as MATLAB's
    ``rpmtrack``), which holds a drift of the speed; or, when the record is too short for that,
    over the whole record (:func:`~diagnostics.orders.mesh_lines.speed_from_mesh_lines`).
    When the lines are not found the declared speed stays (the mesh-line check then says what
    the record shows).

    Returns
    -------
    ShaftAngle
        ``source = "declared"`` (no tachometer); ``method`` says how the speed was obtained and
        a warning gives a correction of more than ``speed_note_tolerance``.
    """
    x, fs = recording.acceleration_m_s2, recording.sample_rate_hz
    refined = angle_from_mesh_ridge(x, fs, recording.start_time_s, gearset, declared_hz,
                                    settings.speed_search_fraction, settings)
    if refined is None:
        found = speed_from_mesh_lines(x, fs, gearset, declared_hz,
                                      settings.speed_search_fraction, settings)
        if found.speed_hz is None:
            return replace(angle, method="declared")
        refined = replace(angle_from_declared_speed(found.speed_hz, recording.n_samples, fs,
                                                    recording.start_time_s),
                          method="refined from the mesh lines")
    refined = replace(refined, warnings=angle.warnings)
    mean = refined.mean_speed_hz
    off = mean / declared_hz - 1.0
    if abs(off) > settings.speed_note_tolerance:
        lo, hi = refined.speed_range_hz
        refined = refined.with_warning(
            f"the declared speed of the {gearset.reference_shaft}, {declared_hz:.5g} rev/s, was "
            f"corrected to {mean:.5g} rev/s ({100 * off:+.2f} %; {lo:.5g} to {hi:.5g} rev/s "
            f"over the record), {refined.method}: it puts the declared set's mesh lines on "
            "the record's")
    return refined


def _shaft_words(gearset: GearSet, member: str) -> str:
    """A member as the user would name its shaft, with the ``[sensor]`` key that says so."""
    name = "input" if member == gearset.input_member else member
    return f'the {name} shaft (tachometer_shaft = "{name}")'


def check_tachometer_speed(measured_hz: float, context: GearContext,
                           settings: DiagnosisSettings = DEFAULT_SETTINGS) -> str | None:
    """The tachometer's speed against the declared one: a note, or a refusal naming what fits.

    The pulses give the speed of the shaft the tachometer sits on (``measured_hz``, rev/s, for
    the declared ``tachometer_member`` and ``pulses_per_revolution``). With a declared operating
    point that shaft has a declared speed too (the Willis relations,
    :func:`~diagnostics.kinematics.member_speeds`). Within ``speed_note_tolerance`` they agree;
    up to ``tachometer_speed_tolerance`` the tachometer wins with a note; beyond, one of the two
    facts is wrong and the orders would be too: the diagnosis is refused, with the shafts and
    pulse counts of the declared set the pulse rate does agree with.

    Returns
    -------
    str or None
        The note, when the two differ by more than ``speed_note_tolerance``.

    Raises
    ------
    InputError
        The two differ by more than ``tachometer_speed_tolerance``.
    """
    if context.operating is None:
        return None
    gs = context.gearset
    member = context.tachometer_member or gs.reference_shaft
    ppr = context.pulses_per_revolution
    speeds = member_speeds(gs, context.operating)
    declared = abs(getattr(speeds, f"{member}_hz"))
    if declared == 0.0:
        return None                       # a held member is refused when the facts are read
    off = measured_hz / declared - 1.0
    if abs(off) <= settings.speed_note_tolerance:
        return None
    said = (f"the pulses give {measured_hz:.4g} rev/s for {_shaft_words(gs, member)} at "
            f"{ppr} pulse(s) per revolution; its declared speed is {declared:.4g} rev/s")
    if abs(off) <= settings.tachometer_speed_tolerance:
        return f"{said} ({100 * off:+.2f} %): the tachometer's speed is used"
    rate = measured_hz * ppr
    fits = []
    for other in ("carrier", "sun", "ring", "planet"):
        v = abs(getattr(speeds, f"{other}_hz"))
        if v == 0.0:
            continue
        k = max(1, round(rate / v))
        err = abs(rate / (k * v) - 1.0)
        if err <= settings.tachometer_speed_tolerance and abs(rate / v - k) <= 0.25:
            fits.append((k != ppr, other != member, err, other, k))
    # One fact wrong (the shaft or the pulse count) explains more than two wrong together.
    single = [f for f in fits if not (f[0] and f[1])]
    ways = []
    for _, _, _, other, k in sorted(single or fits)[:2]:
        parts = []
        if other != member:
            parts.append(f"the tachometer is on {_shaft_words(gs, other)}")
        if k != ppr:
            parts.append(f"it gives {k} pulses per revolution "
                         f"(tachometer_pulses_per_revolution = {k})")
        ways.append(" and ".join(parts))
    hint = ("; they agree if " + ", or if ".join(ways)) if ways else (
        f"; no shaft of the declared set turns at a whole fraction of the pulse rate "
        f"{rate:.4g} Hz: check the declared speed ([operating]) and the gear set")
    raise InputError(f"the tachometer contradicts the declared speed: {said}{hint}")


def track_orders(recording: Recording, angle: ShaftAngle, gearset: GearSet,
                 settings: DiagnosisSettings = DEFAULT_SETTINGS) -> TrackedRecord:
    """Stage 2: record checks and computed order tracking of one record.

    Raises
    ------
    InsufficientDataError
        A constant acceleration channel, or a sample rate too low for the mesh order and its
        sidebands at the highest speed of the record.
    """
    x = recording.acceleration_m_s2
    _check_not_constant(x, recording.source)
    _check_sample_rate(recording, angle, gearset, settings)
    signal = order_track(x, recording.sample_rate_hz, angle, whole_revolutions=True,
                         t0=recording.start_time_s, upsample=settings.tracking_upsample)
    clip = clipping_warning(x, settings)
    return TrackedRecord(signal, angle.source, (*angle.warnings, *([clip] if clip else [])),
                         angle.mean_speed_hz, angle.method or angle.source,
                         angle.angle_error_rms_rad)


def _check_not_constant(x: np.ndarray, source: str | None) -> None:
    hi, lo = float(np.max(x)), float(np.min(x))
    if hi - lo == 0.0:
        raise InsufficientDataError(f"the acceleration channel is constant (every sample = "
                                    f"{hi:g} m/s^2): there is no vibration to analyse; check "
                                    "the sensor, its cable and the channel recorded", source)


def _check_sample_rate(recording: Recording, angle: ShaftAngle, gearset: GearSet,
                       settings: DiagnosisSettings) -> None:
    orders = gearset.reference_orders()
    top_order = (orders.mesh + settings.max_shift(gearset.n_planets)
                 + settings.sample_rate_member_orders * max(orders.sun, orders.ring,
                                                            orders.planet))
    v_max = angle.speed_range_hz[1]
    needed_fs = 2.0 * settings.nyquist_margin * top_order * v_max
    if recording.sample_rate_hz < needed_fs:
        raise InsufficientDataError(
            f"sample rate {recording.sample_rate_hz:g} Hz is too low for the mesh order "
            f"{orders.mesh:g} and its sidebands at {v_max:.3f} rev/s: it needs at least "
            f"{needed_fs:.0f} Hz", recording.source)


def clipping_warning(x: np.ndarray, settings: DiagnosisSettings = DEFAULT_SETTINGS) -> str | None:
    """A warning when more than ``clip_fraction`` of the samples sit at the record's extremes in
    runs (a saturated amplifier or converter), else None."""
    hi, lo = float(x.max()), float(x.min())
    span = hi - lo
    if span <= 0:
        return None             # no rails to sit at (a constant record is refused before)
    tol = settings.clip_rail_tolerance * span
    at_rail = (x >= hi - tol) | (x <= lo + tol)
    runs = np.count_nonzero(at_rail[1:] & at_rail[:-1])
    if at_rail.mean() > settings.clip_fraction and runs >= settings.clip_min_runs:
        return (f"the record looks clipped: {100 * at_rail.mean():.2f} % of samples sit at its "
                f"extremes ({lo:g}, {hi:g} m/s^2); lower the gain or raise the input range")
    return None


def check_machine(tracked: TrackedRecord, gearset: GearSet, source: str | None,
                  settings: DiagnosisSettings = DEFAULT_SETTINGS,
                  recording: Recording | None = None,
                  known: tuple[KnownLine, ...] = ()) -> MeshLineCheck:
    """Stage 2b: the record shows the declared set's mesh lines, or no fault is attributed.

    (:func:`~diagnostics.orders.mesh_lines.check_mesh_lines`: the lines ``l H_m + k`` the
    planet-pass windows spread each mesh harmonic over.) Sidebands are only evidence about a
    machine whose mesh is there: a record of another machine, or one tracked at a wrong speed or
    with a wrong gear set, holds lines that a fit at the declared orders would read as families.

    Raises
    ------
    InsufficientDataError
        Fewer than ``mesh_min_lines`` expected lines stand ``mesh_line_db`` above the floor:
        the message lists what the record shows instead (its strongest lines near the mesh
        frequency and the speed they would mean) and, without a tachometer, the speed within
        ``speed_hint_fraction`` of the one used at which the declared set's pattern of mesh
        lines is on the record's lines, if there is one (``recording`` given).
    """
    check = check_mesh_lines(tracked.signal, gearset, settings, known)
    if check.passed:
        return check
    speed = tracked.mean_speed_hz
    if not math.isfinite(speed):
        speed = float(np.mean(tracked.signal.speed_range_hz))
    message = describe_missing(check, gearset, speed)
    if recording is not None and tracked.speed_source == "declared":
        wide = speed_from_mesh_lines(recording.acceleration_m_s2, recording.sample_rate_hz,
                                     gearset, speed, settings.speed_hint_fraction, settings)
        if wide.speed_hz is not None:
            mesh_hz = gearset.reference_orders().mesh * wide.speed_hz
            levels = ", ".join(f"{v:.0f}" for v in wide.line_snr_db)
            message += (f". The declared set's pattern of mesh lines fits lines of the record at "
                        f"{wide.speed_hz:.5g} rev/s of the {gearset.reference_shaft} "
                        f"({wide.speed_hz / speed:.4g} times the speed used; {levels} dB over "
                        f"the floor): if the machine is this set at that speed, declare it "
                        f"(operating.mesh_frequency_hz = {mesh_hz:.6g}); lines of another "
                        "machine can fit it by chance")
    raise InsufficientDataError(message, source)


def _gearbox(gs: GearSet) -> tuple:
    return (gs.sun_teeth, gs.planet_teeth, gs.ring_teeth, gs.fixed,
            tuple(round(float(a), 9) for a in gs.planet_angles_rad))


def check_same_gearbox(context: GearContext, baseline: GearContext, source: str | None) -> None:
    """A baseline is of the record's gearbox: the same tooth counts, planets and held member.

    Raises
    ------
    InputError
        The two gear sets differ (named after the baseline's source).
    """
    a, b = context.gearset, baseline.gearset
    if _gearbox(a) != _gearbox(b):
        raise InputError(
            f"the baseline's gear set ({b.sun_teeth}/{b.planet_teeth}/{b.ring_teeth}, "
            f"{b.n_planets} planets, {b.fixed} fixed) is not the record's "
            f"({a.sun_teeth}/{a.planet_teeth}/{a.ring_teeth}, {a.n_planets} planets, "
            f"{a.fixed} fixed): a baseline must be a healthy record of the same gearbox", source)


def check_same_speed(tracked: TrackedRecord, baseline: TrackedRecord,
                     settings: DiagnosisSettings, source: str | None) -> None:
    """A baseline runs at the record's speed (within ``baseline_speed_tolerance``): the held
    member's grid lines move with the speed (the load and the transfer path change with it).

    Raises
    ------
    InputError
        The mean speeds differ by more (named after the baseline's source).
    """
    v, vb = tracked.mean_speed_hz, baseline.mean_speed_hz
    if math.isfinite(v) and math.isfinite(vb) and abs(vb / v - 1.0) > \
            settings.baseline_speed_tolerance:
        raise InputError(f"the baseline runs at {vb:.5g} rev/s of the reference shaft and the "
                         f"record at {v:.5g} rev/s ({100 * (vb / v - 1):+.1f} %): a baseline "
                         "must be recorded at the record's operating point", source)


def check_record_length(tracked: TrackedRecord, orders: MemberOrders, source: str | None,
                        settings: DiagnosisSettings = DEFAULT_SETTINGS) -> tuple[str, ...]:
    """Stage 3: whether the record holds the revolutions that separate the families.

    On a turning carrier a family is seen by the fractional part of its orders against the
    healthy grid of whole orders, so the judgeable families' fractions and the grid (0) should be
    ``separation_bins`` resolution bins apart (:func:`~diagnostics.orders.order_spectrum.
    required_revolutions` on the circle of one order). What this record does not resolve is a
    fact of it, not a reason to refuse what it does (:meth:`MemberOrders.in_record`): two
    families closer than ``merge_bins`` bins coincide in it (judged as ``Z_s = Z_p`` families
    are), a family closer to the grid than ``refuse_below * separation_bins`` bins is not
    judged; each is a warning with the revolutions that would separate them.

    Returns
    -------
    tuple of str
        The warnings: families coinciding in this record, families it cannot tell from the
        grid, and a record shorter than the separation of the rest needs.

    Raises
    ------
    InsufficientDataError
        Every judgeable family is closer to the grid than the record resolves (nothing can be
        judged); the message gives the length that would judge the farthest.
    """
    revs = tracked.signal.revolutions
    speed = tracked.signal.speed_range_hz[0]
    if not orders.rotating_carrier:
        # No planet-pass grid: input-shaft orders, whole orders one apart.
        needed = math.ceil(settings.separation_bins - 1e-9)
        if revs >= needed:
            return ()
        msg = (f"the record holds {revs:.1f} {orders.reference_shaft} revolutions; separating the "
               f" sidebands (1.0000 orders apart) needs {needed} ({needed / speed:.1f} s at "
               f"{speed:.3f} rev/s)")
        if revs < settings.refuse_below * needed:
            raise InsufficientDataError(msg + ": record a longer run", source)
        return (msg,)
    seen = orders.in_record(revs, settings)

    def length(distance: float) -> str:
        n = separating_revolutions(distance, settings)
        return f"{n} ({n / speed:.1f} s at {speed:.3f} rev/s)"

    judged = [m for m in seen.judgeable if seen.grid_distance(m) > 1e-9]
    if seen.unresolved and not judged:
        m, d = max(seen.unresolved.items(), key=lambda item: item[1])
        raise InsufficientDataError(
            f"the record holds {revs:.1f} {orders.reference_shaft} revolutions; separating the "
            f"healthy grid and {m} sidebands ({d:.4f} orders apart) needs {length(d)}: record a "
            "longer run", source)
    notes = [f"the {m} family lies {d:.4f} orders from the healthy grid, closer than the "
             f"record's {revs:.1f} revolutions resolve ({length(d)} would separate them): the "
             f"{m} is not judged" for m, d in seen.unresolved.items()]
    groups: dict[str, list[float]] = {"healthy grid": [0.0]}
    for m in judged:
        partner = next((g for g in groups if g != "healthy grid"
                        and any(seen.coincide(m, o) for o in g.split(" and "))), None)
        fractions = [orders.members[m] % 1.0, (1.0 - orders.members[m] % 1.0) % 1.0]
        if partner is None:
            groups[m] = fractions
            continue
        groups[f"{partner} and {m}"] = groups.pop(partner) + fractions
        for o in partner.split(" and "):
            if seen.coincide(m, o) and not coinciding(orders.members, m, o):
                d = orders.separation(m, o)
                notes.append(f"the {o} and {m} sideband families are {d:.4f} orders apart, "
                             f"closer than the record's {revs:.1f} revolutions resolve "
                             f"({length(d)} would separate them): they are judged as "
                             "coinciding families")
    need = required_revolutions(groups, period=1.0, separation_bins=settings.separation_bins)
    if revs < need.whole_revolutions:
        notes.append(f"the record holds {revs:.1f} {orders.reference_shaft} revolutions; "
                     f"separating the {' and '.join(need.closest_families)} sidebands "
                     f"({need.min_separation:.4f} orders apart) needs {need.whole_revolutions} "
                     f"({need.whole_revolutions / speed:.1f} s at {speed:.3f} rev/s)")
    return tuple(notes)


def attribute(analysis: FamilyAnalysis, tracked: TrackedRecord, context: GearContext,
              settings: DiagnosisSettings = DEFAULT_SETTINGS) -> AttributionResult:
    """Stage 5: attributions of the detected families, with their envelopes.

    The planets' positions are known with a tachometer on a turning carrier: the angle is then
    0 at the pulse, and planet 1 enters the transducer's view ``planet1_offset_deg`` later.
    """
    planet_known = (tracked.speed_source == "tachometer" and analysis.orders.rotating_carrier
                    and context.tachometer_locates_planets)
    view = PlanetView(context.gearset.planet_angles_rad,
                      context.planet1_offset_deg / 360.0) if planet_known else None

    def envelope_of(family: FamilyEvidence):
        return envelope_analysis(family, analysis, tracked.signal, view, settings)

    return attribute_families(analysis, envelope_of, planet_known, settings)


def indicators(tracked: TrackedRecord, baseline: TrackedRecord | None,
               gearset: GearSet) -> dict[str, float]:
    """Stage 7: condition indicators of the synchronous average (NA4 against the baseline's,
    when it has the same samples per revolution)."""
    tsa = synchronous_average(tracked.signal)
    base_tsa = None
    if baseline is not None and baseline.signal.samples_per_rev == tracked.signal.samples_per_rev:
        base_tsa = [synchronous_average(baseline.signal).signal]
    values = condition_indicators(tsa, gearset.reference_orders().mesh,
                                  n_sidebands=gearset.n_planets, baseline=base_tsa)
    return {k: float(v) for k, v in values.items()}


def rank_attributions(attributions: Iterable[Attribution]) -> tuple[Attribution, ...]:
    """Attributions most confident first; among equally confident ones (a saturated p-value) the
    stronger evidence first (the highest line SNR), so that the top attribution is the member the
    spectrum shows most clearly. The one ranking of a report, single-record or combined."""
    return tuple(sorted(attributions, key=lambda a: (a.confidence, max(
        (e.snr_db for e in a.evidence), default=-math.inf)), reverse=True))


@dataclass(frozen=True)
class Verdict:
    """The report fields that follow from its attributions and its unjudged members."""

    healthy: bool
    unjudged: tuple[UnjudgedMember, ...]
    judged_members: tuple[Source, ...]
    healthy_qualification: str | None


def verdict(attributions: Sequence[Attribution], unjudged: Iterable[UnjudgedMember]) -> Verdict:
    """``healthy``, ``unjudged``, ``judged_members`` and ``healthy_qualification`` of a report.

    The one owner of these fields, for a single record (:func:`assemble_report`) and for the
    combination of a long record's segments (:mod:`diagnostics.segmented`). A member attributed
    is judged (its run-out is seen), so it is never unjudged; ``judged_members`` are the others,
    in the order sun, ring, planet; ``healthy`` is no attribution at all, and a healthy report
    with an unjudged member says what ``healthy`` covers.
    """
    attributed = {a.source for a in attributions}
    missing = tuple(u for u in unjudged if u.member not in attributed)
    judged = tuple(m for m in MEMBERS if m not in {u.member for u in missing})
    qualification = None
    if missing and not attributions:
        qualification = (f"healthy as far as the {' and '.join(judged) or 'no member'} "
                         f"{'goes' if len(judged) == 1 else 'go'}; "
                         f"{' and '.join(u.member for u in missing)} cannot be judged from this "
                         "record")
    return Verdict(not attributions, missing, judged, qualification)


def reported_confidence(attribution: Attribution, tachometer: bool) -> float:
    """The contract's ``confidence``: the probability that the attributed member is faulty.

    The calibrated probability that the attribution's evidence is a run-out's
    (:func:`~diagnostics.attribution.calibration.calibrated`), shared among the members of a
    split: coinciding families that nothing in the record tells apart (``coincides_with`` without
    ``decided_by``) are one fault of one of ``k`` members, each as likely as the others, so each
    is faulty with ``1 / k`` of that probability.
    """
    p = calibrated(attribution, tachometer=tachometer)
    if attribution.coincides_with and attribution.decided_by is None:
        p /= 1 + len(attribution.coincides_with)
    return round(p, 4)


def assemble_report(recording: Recording, tracked: TrackedRecord, gearset: GearSet,
                    analysis: FamilyAnalysis, attributions: list[Attribution],
                    ambiguities: list[str], warnings: list[str],
                    indicator_values: dict[str, float],
                    unjudged: list[tuple[str, str]] | None = None,
                    baseline: BaselineComparison | None = None) -> DiagnosisReport:
    """Stage 8: the report, attributions ranked (:func:`rank_attributions`).

    ``unjudged`` (member, reason) become the report's ``unjudged``; ``healthy``,
    ``judged_members`` and ``healthy_qualification`` follow from the ranked attributions and
    them (:func:`verdict`, shared with the combination of a long record's segments);
    ``baseline`` is the held member's comparison with the baseline record.
    """
    tachometer = tracked.speed_source == "tachometer"
    ranked = rank_attributions([a.model_copy(update={"confidence": reported_confidence(
        a, tachometer)}) for a in attributions])
    judged = verdict(ranked, (UnjudgedMember(member=m, reason=why) for m, why in unjudged or []))
    revs = round(tracked.signal.revolutions, 3)
    rotating, o = analysis.orders.rotating_carrier, gearset.reference_orders()
    return DiagnosisReport(
        record=RecordSummary(format=recording.format, sample_rate_hz=recording.sample_rate_hz,
                             duration_s=recording.duration_s,
                             carrier_revolutions=revs if rotating else 0.0,
                             speed_source=tracked.speed_source,
                             speed_hz=round(tracked.mean_speed_hz, 6)
                             if math.isfinite(tracked.mean_speed_hz) else None,
                             speed_method=tracked.speed_method or tracked.speed_source,
                             reference_shaft=analysis.orders.reference_shaft, revolutions=revs,
                             source=recording.source),
        orders=OrdersUsed(mesh=o.mesh, sun=o.sun, ring=o.ring, planet=o.planet,
                          planet_pass=o.planet_pass),
        attributions=ranked, ambiguities=tuple(ambiguities), warnings=tuple(warnings),
        indicators=indicator_values, families=summarize(analysis.families),
        healthy=judged.healthy, unjudged=judged.unjudged, judged_members=judged.judged_members,
        healthy_qualification=judged.healthy_qualification,
        known_lines=tuple(KnownLineSummary(order=round(k.line.order, 6), label=k.line.label,
                                           source=k.line.source, amplitude=k.amplitude,
                                           snr_db=k.snr_db, explains=k.explains)
                          for k in analysis.known), baseline=baseline)
