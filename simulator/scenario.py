"""Scenario files: the validated, immutable description of one simulation (contract: scenario file).

A scenario is the TOML (or the same fields as JSON) of the contract (docs/contract.md): tables
``[gearset]``, ``[operating]``, ``[model]``, ``[physics]``, ``[[faults]]`` and ``[sensor]``. Every
value is checked here, at the edge; the rest of the simulator takes the resulting objects as given.

Types are strict: ``sun_teeth = "80"`` or ``tooth_separation = "yes"`` is an error naming the key,
never a silent conversion. Integers are accepted for real numbers (TOML and JSON write ``500`` for
``500.0``) and arrays for tuples; NaN and infinities are refused everywhere.
"""

from __future__ import annotations

import json
import os
import tomllib
import warnings
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from diagnostics.errors import InputError
from diagnostics.kinematics import (
    GearSet,
    OperatingPoint,
    TachometerShaft,
    tachometer_member,
)
from diagnostics.known_lines import KnownLinesSection, Stage
from diagnostics.validation import validated

Convention = Literal["physical", "paper"]
FmForm = Literal["phase", "paper"]
Modulation = Literal["am", "fm", "am+fm"]
HeldMember = Literal["spring", "constraint"]

_FROZEN = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)

# TOML and JSON arrays arrive as lists: a tuple field takes them, its items stay strict.
Values = Annotated[tuple[float, ...], Field(strict=False)]
Vector3 = Annotated[tuple[float, float, float], Field(strict=False)]

#: Longest kept record (s). With ``MAX_SAMPLES`` of the record module it bounds the memory a
#: simulation may ask for.
MAX_DURATION_S = 3600.0
#: Highest output sample rate (Hz): 1 MHz, beyond any accelerometer's band.
MAX_SAMPLE_RATE_HZ = 1.0e6


class ModelOptions(BaseModel):
    """``[model]``: which form of the equations to integrate.

    Parameters
    ----------
    convention : {"physical", "paper"}
        ``physical`` derives every planet's mesh phase, run-out phase and planet-pass window from
        the same planet angle (obeys the McFadden-Smith rule); ``paper`` uses Eqs. (9)-(16) as
        printed. See the conventions (docs/conventions.md).
    fm_form : {"phase", "paper"}
        ``phase``: the mesh phase is the integral of ``B(t) omega_m`` (stationary FM);
        ``paper``: ``B(t) omega_m t`` as printed in Eqs. (11a), (12a), (14a), (15a), with ``t = 0``
        at the start of the kept record.
    harmonics : int
        Number ``L`` of mesh harmonics in Eqs. (10), (13).
    tooth_separation : bool
        Apply ``h = 0`` when the mesh deflection is negative (Eq. 2).
    gamma_sr_deg : float
        Phase ``gamma_sr`` between the sun and ring meshes of a planet, Eqs. (10b), (13b).
    gamma_deg : float
        Phase ``Gamma`` between transmission error and mesh stiffness, Eq. (13).
    runout_displacement : bool
        Add the run-out displacements ``E_jp - E_pj`` of Eq. (9) to the mesh deflection (1b).
    step_s : float, optional
        Integrator step; by default it follows from the highest natural frequency and the
        output rate (:func:`simulator.integrator.choose_step`).
    transient_s : float, optional
        Start-up time integrated and dropped before the kept record; by default from the slowest
        modal decay (:func:`simulator.integrator.transient_duration`).
    """

    model_config = _FROZEN

    convention: Convention = "physical"
    fm_form: FmForm = "phase"
    harmonics: int = Field(default=1, ge=1, le=20)
    tooth_separation: bool = True
    gamma_sr_deg: float = 0.0
    gamma_deg: float = 0.0
    runout_displacement: bool = False
    step_s: float | None = Field(default=None, gt=0.0, lt=1e-2)
    transient_s: float | None = Field(default=None, ge=0.0, le=60.0)


class MemberPhysics(BaseModel):
    """``[physics.sun]`` etc.: optional overrides of one member's parameters (SI units)."""

    model_config = _FROZEN

    mass_kg: float | None = Field(default=None, gt=0.0)
    inertia_kg_m2: float | None = Field(default=None, gt=0.0)
    inertia_over_r2_kg: float | None = Field(default=None, gt=0.0)
    base_radius_m: float | None = Field(default=None, gt=0.0)
    bearing_stiffness_n_per_m: Vector3 | None = None
    bearing_damping_ratio: float | None = Field(default=None, ge=0.0, lt=1.0)

    @field_validator("bearing_stiffness_n_per_m")
    @classmethod
    def _non_negative(cls, v: tuple[float, float, float] | None) -> Any:
        if v is not None and min(v) < 0.0:
            raise ValueError(f"stiffnesses must be >= 0 N/m (0 = free), got {list(v)}")
        return v

    @model_validator(mode="after")
    def _one_inertia(self) -> MemberPhysics:
        if self.inertia_kg_m2 is not None and self.inertia_over_r2_kg is not None:
            raise InputError("give inertia_kg_m2 or inertia_over_r2_kg, not both")
        return self


class PhysicsSection(BaseModel):
    """``[physics]``: optional overrides; every key defaults to the documented example set.

    Stiffness variations and transmission errors may be a number (first harmonic) or a list with
    one value per harmonic ``l = 1..L``.

    ``held_member`` (extension) says how the member of ``gearset.fixed`` is held about its axis:
    ``"spring"`` (default) by the torsional support ``k_u`` of Eq. (7b), Section 2.1's "large
    value representing the stiffness of the holding structure"; ``"constraint"`` rigidly
    (``u = 0``, the limit ``k_u -> infinity``): its rotational coordinate leaves the model, which
    then has ``3(N+3) - 1`` degrees of freedom, and a ``k_u`` given for it is not used.
    """

    model_config = _FROZEN

    held_member: HeldMember | None = None

    mesh_stiffness_sp_n_per_m: float | None = Field(default=None, gt=0.0)
    mesh_stiffness_rp_n_per_m: float | None = Field(default=None, gt=0.0)
    mesh_stiffness_variation_sp_n_per_m: float | Values | None = None
    mesh_stiffness_variation_rp_n_per_m: float | Values | None = None
    transmission_error_sp_um: float | Values | None = None
    transmission_error_rp_um: float | Values | None = None
    mesh_damping_ratio: float | None = Field(default=None, ge=0.0, lt=1.0)
    module_mm: float | None = Field(default=None, gt=0.0)
    face_width_mm: float | None = Field(default=None, gt=0.0)
    sun: MemberPhysics | None = None
    ring: MemberPhysics | None = None
    carrier: MemberPhysics | None = None
    planet: MemberPhysics | None = None


class FaultCoefficients(BaseModel):
    """``[faults.am]`` / ``[faults.fm]``: explicit modulation coefficients of Eqs. (11)-(15).

    ``beta`` and ``vartheta`` modulate the transmission error of the sun and ring meshes,
    ``kappa`` and ``tau`` their mesh stiffness (for ``[faults.fm]`` these are the hatted
    coefficients). Each ``<name>_phase_deg`` is the whole phase inside the sine of its term, a
    number or one value per planet. For a sun or ring fault a single number is planet 1's phase and
    the other planets' follow from the planet angles and the convention.
    """

    model_config = _FROZEN

    beta: float = 0.0
    vartheta: float = 0.0
    kappa: float = 0.0
    tau: float = 0.0
    beta_phase_deg: float | Values = 0.0
    vartheta_phase_deg: float | Values = 0.0
    kappa_phase_deg: float | Values = 0.0
    tau_phase_deg: float | Values = 0.0


class Fault(BaseModel):
    """``[[faults]]``: one run-out error (Eq. 9) and the modulations it causes.

    Parameters
    ----------
    member : {"sun", "ring", "planet"}
    planet : int, optional
        1-based planet number (planet faults only).
    runout_um : float
        Run-out (eccentricity) amplitude ``E_j`` in micrometres.
    phase_deg : float
        Initial angle ``epsilon_j`` of the run-out vector.
    modulation : {"am", "fm", "am+fm"}
        Which modulations the run-out causes.
    am, fm : FaultCoefficients, optional
        Explicit coefficients that replace the run-out mapping of :mod:`simulator.faults`.
    """

    model_config = _FROZEN

    member: Literal["sun", "ring", "planet"]
    planet: int | None = Field(default=None, ge=1)
    runout_um: float = Field(default=0.0, ge=0.0, le=1000.0)
    phase_deg: float = 0.0
    modulation: Modulation = "am+fm"
    am: FaultCoefficients | None = None
    fm: FaultCoefficients | None = None

    @model_validator(mode="after")
    def _planet_number(self) -> Fault:
        if self.member == "planet" and self.planet is None:
            raise InputError("a planet fault needs `planet` (1-based planet number)", "planet")
        if self.member != "planet" and self.planet is not None:
            raise InputError(f"`planet` applies to planet faults only, not to member "
                             f"{self.member!r}", "planet")
        return self


class SensorOptions(BaseModel):
    """``[sensor]``: the housing accelerometer and the kept record (Section 2.3, Eqs. 16-18).

    ``speed_drift`` (extension) is the relative change of speed over the record (0.02: the speed
    rises linearly by 2 % of its mean from start to end, the mean being the operating point).

    The tachometer channel (extensions, the same keys the diagnosis reads, docs/cli.md):

    ``tachometer_shaft``
        The shaft the probe sits on: ``"input"`` (the driven-in member), ``"output"`` (the
        carrier, or the ring when the carrier is held) or a turning member; ``None`` (default)
        the reference shaft, the carrier or the input when the carrier is held
        (:func:`simulator.sensor.tachometer_shaft`). A held member is refused.
    ``tachometer_pulses_per_revolution``
        Pulses per revolution of that shaft (1: a reflective tape; 60: an encoder).
    ``planet1_offset_deg``
        Carrier angle (degrees) from the carrier tachometer's pulse to planet 1 entering the
        transducer's view: the pulse comes at carrier angle ``-planet1_offset_deg`` (planet 1
        enters at 0, ``t = 0``). 0 (default) puts the pulse where planet 1 enters. It places the
        pulse of a tachometer on the carrier only; another shaft's pulses come at whole
        fractions of that shaft's own turn from ``t = 0``, and say nothing of the planets.
    """

    model_config = _FROZEN

    sample_rate_hz: float = Field(default=20000.0, gt=0.0, le=MAX_SAMPLE_RATE_HZ)
    duration_s: float = Field(default=2.0, gt=0.0, le=MAX_DURATION_S)
    s_sun: float | Values = 0.0
    s_ring: float | Values = 1.0
    carrier_rotation: bool = True
    noise_rms_m_s2: float = Field(default=0.0, ge=0.0)
    tachometer: bool = True
    tachometer_shaft: TachometerShaft | None = None
    tachometer_pulses_per_revolution: int = Field(default=1, ge=1)
    planet1_offset_deg: float = 0.0
    seed: int = Field(default=0, ge=0)
    speed_drift: float = Field(default=0.0, ge=-0.2, le=0.2)


class Scenario(BaseModel):
    """A whole scenario file (contract: "Scenario file")."""

    model_config = _FROZEN

    gearset: GearSet
    operating: OperatingPoint
    model: ModelOptions = ModelOptions()
    physics: PhysicsSection = PhysicsSection()
    faults: Annotated[tuple[Fault, ...], Field(strict=False)] = ()
    sensor: SensorOptions = SensorOptions()
    #: The rest of the gearbox, for the diagnosis of the record (not simulated: the model is
    #: the planetary set alone); carried in the record's scenario.
    stages: Annotated[tuple[Stage, ...], Field(strict=False)] = ()
    known_lines: KnownLinesSection = KnownLinesSection()

    @model_validator(mode="after")
    def _faults_fit_gearset(self) -> Scenario:
        n = self.gearset.n_planets
        for k, fault in enumerate(self.faults):
            if fault.planet is not None and fault.planet > n:
                raise InputError(f"planet {fault.planet} does not exist: the gear set has {n} "
                                 f"planets (1..{n})", f"faults[{k}].planet")
            for table in ("am", "fm"):
                coeffs = getattr(fault, table)
                if coeffs is None:
                    continue
                for name in ("beta", "vartheta", "kappa", "tau"):
                    phase = getattr(coeffs, f"{name}_phase_deg")
                    if isinstance(phase, tuple) and len(phase) != n:
                        raise InputError(f"{len(phase)} phases for {n} planets: give one number "
                                         f"or {n} values", f"faults[{k}].{table}.{name}_phase_deg")
        return self

    @model_validator(mode="after")
    def _tachometer_turns(self) -> Scenario:
        """A tachometer on a member that does not turn gives no pulses: refused by its key."""
        if self.sensor.tachometer_shaft is not None:
            tachometer_member(self.gearset, self.sensor.tachometer_shaft,
                              "sensor.tachometer_shaft")
        return self

    def to_json_dict(self) -> dict[str, Any]:
        """The scenario as plain JSON-able data (what MCAP metadata and side files store)."""
        return json.loads(self.model_dump_json())


SECTIONS = ("gearset", "operating", "model", "physics", "faults", "sensor", "stages",
            "known_lines")


def scenario_from_dict(data: dict[str, Any], source: str | None = None) -> Scenario:
    """Validate a scenario given as a mapping (parsed TOML or JSON).

    Parameters
    ----------
    data : dict
        Tables as in the contract.
    source : str, optional
        File name to put in front of error messages.

    Raises
    ------
    InputError
        Names the file and the dotted key at fault and says what would work.
    """
    try:
        return _validated_scenario(data)
    except InputError as exc:
        if not source:
            raise
        raise in_file(exc, source) from None


def in_file(exc: InputError, source: str) -> InputError:
    """The same error with the file it is about in front of its key (``FILE: sensor.seed: ...``)."""
    where = f"{source}: {exc.where}" if exc.where else source
    return type(exc)(exc.reason, where, supply=exc.supply)


def _validated_scenario(data: dict[str, Any]) -> Scenario:
    if not isinstance(data, dict):
        raise InputError("a scenario is a table of tables ([gearset], [operating], ...)")
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise InputError(f"unknown table {unknown[0]!r}; the tables are {', '.join(SECTIONS)}")
    for required in ("gearset", "operating"):
        if required not in data:
            raise InputError(f"required table [{required}] is missing")
    # Geometry warnings are raised inside pydantic's validator: re-issue them here, once each,
    # so that they are not filtered as repeats of one pydantic source line.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scenario = validated(Scenario, data)
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return scenario


def read_tables(source: str | os.PathLike[str] | bytes | bytearray | memoryview, *,
                name: str | None = None) -> dict[str, Any]:
    """Parse a TOML file (JSON when its name ends in ``.json``) into its tables.

    Used for scenarios and for the gear tables a diagnosis is given (``[gearset]``,
    ``[operating]``, ``[sensor]``).

    Parameters
    ----------
    source : path or bytes
        The file, or its content.
    name : str, optional
        What error messages call the source (default: the path, or ``"<bytes>"``); its
        extension chooses JSON or TOML for bytes.

    Raises
    ------
    InputError
        A missing or unreadable file, content that is not UTF-8 text (the first bad byte and its
        offset), or a syntax error; every message starts with the file name.
    """
    if isinstance(source, bytes | bytearray | memoryview):
        raw, where = bytes(source), name or "<bytes>"
    else:
        where = name or os.fspath(source)
        try:
            raw = Path(source).read_bytes()
        except FileNotFoundError:
            raise InputError("no such file; give the path of a TOML file", where) from None
        except IsADirectoryError:
            raise InputError("is a folder; give the path of a TOML file", where) from None
        except OSError as exc:
            raise InputError(f"cannot be read ({exc.strerror})", where) from None
    kind = "JSON" if where.lower().endswith(".json") else "TOML"
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file: byte 0x{raw[exc.start]:02x} at offset {exc.start} is "
                         f"not UTF-8; give a {kind} text file", where) from None
    try:
        data = json.loads(text) if kind == "JSON" else tomllib.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"not valid {kind}: {exc}", where) from None
    if not isinstance(data, dict):
        raise InputError(f"the {kind} must be a table of tables ([gearset], [operating], ...)",
                         where)
    return data


def load_scenario(source: str | os.PathLike[str] | bytes | bytearray | memoryview, *,
                  name: str | None = None) -> Scenario:
    """Read and validate a scenario TOML (or ``.json``) file, or its content as bytes.

    Parameters
    ----------
    source : path or bytes
    name : str, optional
        What error messages call the source (see :func:`read_tables`).

    Raises
    ------
    InputError
        Missing, unreadable or unparsable file, or any invalid key; the message starts with the
        file name.
    """
    where = name or ("<bytes>" if isinstance(source, bytes | bytearray | memoryview)
                     else os.fspath(source))
    return scenario_from_dict(read_tables(source, name=where), where)
