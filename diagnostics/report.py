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
    """One spectral line that supports an attribution."""

    model_config = _FROZEN

    order: float
    family: str
    amplitude: float
    snr_db: float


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
    healthy: bool = True
