"""The diagnosis report (contract: "Diagnosis report"), as validated immutable models."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Source = Literal["sun", "ring", "planet"]
ModulationKind = Literal["am", "fm", "am+fm"]

_FROZEN = ConfigDict(frozen=True)


class RecordSummary(BaseModel):
    """What was analysed."""

    model_config = _FROZEN

    format: str
    sample_rate_hz: float
    duration_s: float
    carrier_revolutions: float
    speed_source: Literal["tachometer", "declared"]
    reference_shaft: str = "carrier"
    #: Revolutions of the reference shaft in the analysed record (``carrier_revolutions`` is 0
    #: when the carrier is held: this is then the input shaft's).
    revolutions: float
    source: str | None = None
    #: Mean speed of the reference shaft the orders were computed with (rev/s)...
    speed_hz: float | None = None
    #: ...and how it was obtained: "tachometer", "declared", "refined from the mesh lines"
    #: or "tracked from the mesh line of order H" (no tachometer: speed_source is "declared").
    speed_method: str | None = None


class OrdersUsed(BaseModel):
    """Characteristic orders in orders of the reference shaft (the carrier unless it is held)."""

    model_config = _FROZEN

    mesh: float
    sun: float
    ring: float
    planet: float
    planet_pass: float


class Evidence(BaseModel):
    """One spectral line that supports an attribution, or the summed power of several.

    ``kind = "line"``: one fitted line (``snr_db`` its amplitude over its local noise, dB).
    ``kind = "summed-power"``: the energy detector's figure when it is what detected the family
    (``order`` its strongest line, ``amplitude`` the root of the lines' summed squared
    amplitudes, ``snr_db`` the summed power over the noise, ``lines`` how many were summed,
    ``p_noise`` the chance that noise gives as much). ``kind = "baseline-change"``: a grid line
    that changed against the baseline record.
    """

    model_config = _FROZEN

    order: float
    family: str
    amplitude: float
    snr_db: float
    kind: Literal["line", "summed-power", "baseline-change"] = "line"
    lines: int | None = None
    p_noise: float | None = None


class Attribution(BaseModel):
    """One member judged faulty."""

    model_config = _FROZEN

    source: Source
    planet: int | None = None
    confidence: float = Field(ge=0.0, le=1.0)
    modulation: ModulationKind
    evidence: tuple[Evidence, ...] = ()
    planet_shares: tuple[float, ...] | None = None
    fm_fraction: float | None = None
    method: Literal["sideband-family", "baseline-change"] = "sideband-family"
    #: Members whose sideband families coincide with this one's (the same fractional orders):
    #: the lines could be theirs. ``confidence`` is still the detection probability of the
    #: family; ``decided_by`` says how the member was chosen among them ("planet-pass windows"),
    #: None when it could not be (the attribution is then a split, one entry per member).
    coincides_with: tuple[Source, ...] = ()
    decided_by: str | None = None
    #: ``log10`` of the chance that noise explains the family's evidence (or a baseline change's
    #: detecting statistics), unsaturated (the raw statistic behind ``confidence``, for a
    #: calibration; null for a noise-free record).
    score_log10_p_noise: float | None = None
    #: The detecting lines' power over what stronger lines (other families, the grid) explain of
    #: them, dB; null when nothing explains any of it.
    unexplained_margin_db: float | None = None


class FamilySummary(BaseModel):
    """How strongly one member's sideband family shows in the record."""

    model_config = _FROZEN

    member: Source
    order: float
    lines_tested: int
    lines_significant: int
    energy_ratio: float
    strongest_snr_db: float | None
    judgeable: bool
    #: The detection rule that fired ("strong line", "weak lines", "faint lines",
    #: "summed power"), None when the family is not detected.
    detection_rule: str | None = None


#: What makes a known line of the machine (:mod:`diagnostics.known_lines`).
LineSource = Literal["shaft", "stage mesh", "line frequency", "bearing"]


class KnownLineSummary(BaseModel):
    """A line the rest of the machine is declared to make, inside an analysed band
    (``[[stages]]``, ``[known_lines]``: :mod:`diagnostics.known_lines`): labelled, never
    sideband evidence."""

    model_config = _FROZEN

    #: Order of the reference shaft (the centre of the interval a fixed-frequency line sweeps).
    order: float
    label: str
    source: LineSource
    #: Fitted amplitude and SNR over the local noise (None: not fitted, on the healthy grid or
    #: sweeping more than a bin with the speed).
    amplitude: float | None = None
    snr_db: float | None = None
    #: Candidate sideband lines it explains, ``"member: label"``: taken out of the evidence.
    explains: tuple[str, ...] = ()


class UnjudgedMember(BaseModel):
    """A member the record cannot judge, and why (held without a baseline, or its family on
    the whole-order grid of this record)."""

    model_config = _FROZEN

    member: Source
    reason: str


class BaselineComparison(BaseModel):
    """The record's healthy-grid lines against its baseline's (the held member's judgement):
    what was taken out as a common gain and slope, and what remained. An observation of the
    operating point and the sensor, never a fault by itself."""

    model_config = _FROZEN

    #: ``|g|`` of the fitted model ``a_k = g (1 + s (h_k - H_m) / H_m) b_k`` of the record's
    #: grid lines on the baseline's: how much louder (> 1) or quieter the record is.
    gain_ratio: float
    #: ``arg g`` (degrees): a constant phase offset between the two records' angles; None when
    #: only magnitudes were compared (not both records have a once-per-turn carrier tachometer).
    gain_phase_deg: float | None = None
    #: ``s / H_m`` (``s`` real): the relative change of the gain per order away from the mesh order (a
    #: speed difference moving the lines across the housing's transfer function).
    slope_per_order: float = 0.0
    #: The record's mean speed over the baseline's (None when one is unknown).
    speed_ratio: float | None = None
    #: Grid lines H_m + k compared (``|k| <= 2N + 2``).
    lines_compared: int
    #: RMS of what the gain and slope leave over the RMS of the fitted lines.
    relative_change: float
    #: Lines whose remaining change passed both thresholds (a run-out needs two).
    changed_lines: int
    #: Complex amplitudes compared (both records tachometer-tracked), else magnitudes.
    phase_compared: bool = True


class DiagnosisReport(BaseModel):
    """The report of ``sidebands diagnose --json`` and ``POST /v1/diagnoses``."""

    model_config = _FROZEN

    record: RecordSummary
    orders: OrdersUsed
    attributions: tuple[Attribution, ...]
    ambiguities: tuple[str, ...]
    warnings: tuple[str, ...]
    indicators: dict[str, float]
    families: tuple[FamilySummary, ...] = ()
    #: No member judged faulty (``attributions`` empty). Read it with ``unjudged``: members the
    #: record cannot judge are not judged healthy (``healthy_qualification`` says so).
    healthy: bool = True
    #: Members that cannot be judged from this record, with the reason, every time.
    unjudged: tuple[UnjudgedMember, ...] = ()
    #: The members that were judged (sun, ring, planet less the unjudged ones).
    judged_members: tuple[Source, ...] = ("sun", "ring", "planet")
    #: When ``healthy`` and some member is unjudged: what ``healthy`` covers, in words (e.g.
    #: "healthy as far as the sun and planet go; the ring cannot be judged"); None otherwise.
    healthy_qualification: str | None = None
    #: Lines of the rest of the machine in the analysed bands (declared in the gear-set file).
    known_lines: tuple[KnownLineSummary, ...] = ()
    #: The comparison with the baseline record, whenever one was given and a member is held.
    baseline: BaselineComparison | None = None
