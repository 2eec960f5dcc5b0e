"""Lines of the rest of the machine: further gear stages, shafts, the mains and declared bearings.

A housing accelerometer hears the whole gearbox, not only the planetary set it is diagnosed for:
the mesh of a parallel or a second planetary stage, the once-per-turn lines of every shaft and
their harmonics, the line frequency of the motor's supply, the defect frequencies of the
bearings. Any of them can fall on an order where a run-out of the planetary set would put a
sideband. The diagnosis labels the lines these explain and never counts them as sideband evidence
(:func:`diagnostics.attribution.families.family_evidence`); nothing is known unless declared, in
the gear-set file's ``[[stages]]`` and ``[known_lines]`` tables (docs/cli.md).

Speed chain. The planetary set's input member (the sun, or the ring when the sun is held) turns at
``f_in``, its output (the carrier, or the ring when the carrier is held) at the Willis ratio of
:meth:`~diagnostics.kinematics.GearSet.speed_ratios`. A further stage sits on the input side
(``place = "input"``, between the motor and the set) or on the output side (between the set and
the load); the stages of one side are listed from the set outward, and each turns its outer shaft
from its inner one (the shaft nearer the set):

- parallel (``inner_teeth`` on the inner shaft meshing with ``outer_teeth``):
  ``f_outer = f_inner Z_inner / Z_outer``, mesh ``f_inner Z_inner``;
- planetary (a simple set with one member ``fixed``, its ``inner`` member on the inner shaft, the
  third on the outer one): Willis, ``(w_s - w_c) Z_s = -(w_r - w_c) Z_r``, mesh
  ``Z_s |f_s - f_c|`` spread by its own planet-pass window to ``l f_mesh + k f_c``,
  ``|k| < 2 N`` (the main lobe of the window, as for the diagnosed set, [1]).

Lines locked to a shaft sit at one order of the reference shaft whatever the speed does (the
record is order-tracked); a line of fixed frequency (the mains, a bearing given in Hz) moves in
orders with the speed, and is known over the order interval the record's speed range gives it.

References
----------
.. [1] M. Inalpolat, A. Kahraman, "A theoretical and experimental investigation of modulation
   sidebands of planetary gear sets", J. Sound Vib. 323 (2009) 677-696.
.. [2] R.B. Randall, J. Antoni, "Rolling element bearing diagnostics - a tutorial", Mech. Syst.
   Signal Process. 25 (2011) 485-520 (bearing defect frequencies as orders of a shaft).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from diagnostics.errors import InputError
from diagnostics.kinematics import GearSet, shaft_member
from diagnostics.report import LineSource

_STRICT = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)

StageMember = Literal["sun", "ring", "carrier"]
Place = Literal["input", "output"]


Teeth = Annotated[int, Field(ge=1, le=1000)]


class _StageBase(BaseModel):
    """Where a further stage sits in the speed chain (module docstring)."""

    model_config = _STRICT

    #: Names the stage's outer shaft (for ``[[known_lines.bearings]] shaft`` and the labels).
    name: Annotated[str, Field(min_length=1)]
    place: Place


class ParallelStage(_StageBase):
    """A parallel-axis stage: ``inner_teeth`` on the shaft nearer the planetary set."""

    kind: Literal["parallel"]
    inner_teeth: Teeth
    outer_teeth: Teeth

    def speeds(self, inner_speed: Fraction) -> tuple[Fraction, Fraction, Fraction]:
        """Outer shaft speed, mesh frequency and carrier speed (none: 0) for an inner shaft
        speed (same unit): ``f_inner Z_inner / Z_outer`` and ``f_inner Z_inner``."""
        return (inner_speed * self.inner_teeth / self.outer_teeth,
                inner_speed * self.inner_teeth, Fraction(0))


class PlanetaryStage(_StageBase):
    """A further simple planetary stage: ``inner`` on the shaft nearer the diagnosed set."""

    kind: Literal["planetary"]
    sun_teeth: Teeth
    planet_teeth: Teeth
    ring_teeth: Teeth
    n_planets: Annotated[int, Field(ge=1, le=24)]
    fixed: StageMember
    inner: StageMember

    @field_validator("inner")
    @classmethod
    def _inner_turns(cls, inner: str, info: ValidationInfo) -> str:
        if inner == info.data.get("fixed"):
            raise ValueError(f"the inner member {inner!r} is the held one (fixed = {inner!r}): "
                             "name the member on the shaft nearer the diagnosed set, one of "
                             "the two that turn")
        return inner

    def speeds(self, inner_speed: Fraction) -> tuple[Fraction, Fraction, Fraction]:
        """Outer member speed, mesh frequency and carrier speed for an inner member speed
        (same unit), from Willis' relation ``(w_s - w_c) Z_s = -(w_r - w_c) Z_r``."""
        zs, zr = self.sun_teeth, self.ring_teeth
        base = {"ring": {"sun": Fraction(zs + zr, zs), "ring": Fraction(0), "carrier": Fraction(1)},
                "sun": {"sun": Fraction(0), "ring": Fraction(zr + zs, zr), "carrier": Fraction(1)},
                "carrier": {"sun": Fraction(1), "ring": Fraction(-zs, zr),
                            "carrier": Fraction(0)}}[self.fixed]
        scale = inner_speed / base[self.inner]
        w = {m: v * scale for m, v in base.items()}
        outer = next(m for m in ("sun", "ring", "carrier") if m not in (self.fixed, self.inner))
        return abs(w[outer]), zs * abs(w["sun"] - w["carrier"]), abs(w["carrier"])


Stage = Annotated[ParallelStage | PlanetaryStage, Field(discriminator="kind")]


class BearingLine(BaseModel):
    """A declared bearing defect frequency: an order of its shaft, or a frequency in Hz."""

    model_config = _STRICT

    name: Annotated[str, Field(min_length=1)]
    #: ``"input"``, ``"output"``, a turning member of the set or a stage's name.
    shaft: str = "input"
    order: Annotated[float, Field(gt=0.0)] | None = None
    frequency_hz: Annotated[Annotated[float, Field(gt=0.0)] | None,
                            Field(validate_default=True)] = None
    harmonics: Annotated[int, Field(ge=1, le=50)] = 3

    @field_validator("frequency_hz")
    @classmethod
    def _one_frequency(cls, hz: float | None, info: ValidationInfo) -> float | None:
        if (info.data.get("order") is None) == (hz is None):
            raise ValueError("give exactly one of `order` (per revolution of its shaft, e.g. "
                             "BPFO = 3.585) or `frequency_hz`")
        return hz


class KnownLinesSection(BaseModel):
    """``[known_lines]``: which lines of the machine to label (none by default)."""

    model_config = _STRICT

    #: Harmonics ``1..k`` of every shaft's speed (the set's turning members, every stage's
    #: outer shaft); 0: none.
    shaft_harmonics: Annotated[int, Field(ge=0, le=200)] = 0
    line_frequency_hz: Annotated[float, Field(gt=0.0)] | None = None
    line_harmonics: Annotated[int, Field(ge=1, le=200)] = 10
    #: Harmonics of each further stage's mesh frequency.
    stage_mesh_harmonics: Annotated[int, Field(ge=1, le=20)] = 3
    bearings: Annotated[tuple[BearingLine, ...], Field(strict=False)] = ()


class MachineDescription(BaseModel):
    """The rest of the gearbox: ``[[stages]]`` and ``[known_lines]`` of a gear-set file."""

    model_config = _STRICT

    stages: Annotated[tuple[Stage, ...], Field(strict=False)] = ()
    known_lines: KnownLinesSection = KnownLinesSection()

    @model_validator(mode="after")
    def _names_resolve(self) -> MachineDescription:
        taken = {"input", "output", "sun", "ring", "carrier", "planet"}
        for i, stage in enumerate(self.stages):
            if stage.name in taken:
                raise InputError(f"stage name {stage.name!r} is already a shaft's name (names "
                                 f"in use: {', '.join(sorted(taken))}): choose another",
                                 f"stages.{i}.name")
            taken.add(stage.name)
        for i, b in enumerate(self.known_lines.bearings):
            if b.shaft not in taken - {"planet"}:
                raise InputError(f"bearing {b.name!r} is on shaft {b.shaft!r}, which is not "
                                 f"one of the machine's: {', '.join(sorted(taken - {'planet'}))}",
                                 f"known_lines.bearings.{i}.shaft")
        return self

    @property
    def declares_lines(self) -> bool:
        """Whether anything is declared that can explain a line."""
        k = self.known_lines
        return bool(self.stages or k.shaft_harmonics or k.line_frequency_hz or k.bearings)


@dataclass(frozen=True)
class KnownLine:
    """A line the machine is known to make, over ``[order_lo, order_hi]`` of the reference shaft
    (one order for a shaft-locked line, an interval for one of fixed frequency)."""

    order_lo: float
    order_hi: float
    label: str
    source: LineSource

    @property
    def order(self) -> float:
        """The interval's centre (orders of the reference shaft)."""
        return 0.5 * (self.order_lo + self.order_hi)

    def explains(self, order: float, tolerance: float) -> bool:
        """Whether a line at ``order`` is this one, within ``tolerance`` orders."""
        return self.order_lo - tolerance <= order <= self.order_hi + tolerance


def shaft_speeds(machine: MachineDescription, gearset: GearSet) -> dict[str, Fraction]:
    """Speed of every shaft of the machine per unit input-member speed (unsigned).

    The set's turning members by name and as ``"input"``/``"output"``, and each stage's outer
    shaft by the stage's name (module docstring: the speed chain).
    """
    ratios = gearset.exact_speed_ratios()
    speeds = {m: abs(ratios[m]) for m in ("sun", "ring", "carrier") if m != gearset.fixed}
    for side in ("input", "output"):
        speeds[side] = abs(ratios[shaft_member(gearset, side)])
    for stage, outer, _, _ in _stage_chain(machine, speeds):
        speeds[stage.name] = outer
    return speeds


def _stage_chain(machine: MachineDescription, set_speeds: dict[str, Fraction],
                 ) -> Iterator[tuple[Stage, Fraction, Fraction, Fraction]]:
    """Each stage with its outer shaft speed, mesh frequency and carrier speed, side by side
    from the set outward, starting from the set's ``"input"`` and ``"output"`` speeds."""
    for side in ("input", "output"):
        inner = set_speeds[side]
        for stage in (s for s in machine.stages if s.place == side):
            outer, mesh, carrier = stage.speeds(inner)
            yield stage, outer, mesh, carrier
            inner = outer


def known_lines(machine: MachineDescription, gearset: GearSet,
                reference_speed_hz: tuple[float, float], max_order: float,
                ) -> tuple[KnownLine, ...]:
    """Every declared line below ``max_order``, in orders of the set's reference shaft.

    Parameters
    ----------
    machine : MachineDescription
    gearset : GearSet
        The diagnosed set: its :attr:`~diagnostics.kinematics.GearSet.reference_shaft` is the
        unit of the orders.
    reference_speed_hz : (float, float)
        Lowest and highest speed of the reference shaft over the record (Hz): a line of fixed
        frequency ``f`` is known over ``[f / high, f / low]``.
    max_order : float
        Highest order of interest (the record's Nyquist order).

    Returns
    -------
    tuple of KnownLine
        Sorted by order.
    """
    speeds = shaft_speeds(machine, gearset)
    ref = speeds[gearset.reference_shaft]
    low, high = reference_speed_hz
    if not (0.0 < low <= high):
        raise InputError(f"reference speed range {reference_speed_hz!r} is not a positive "
                         "interval", "reference_speed_hz")
    k = machine.known_lines
    out: list[KnownLine] = []

    def locked(order: Fraction | float, label: str, source: LineSource) -> None:
        o = float(order)
        if 0.0 < o < max_order:
            out.append(KnownLine(o, o, label, source))

    def fixed_hz(hz: float, label: str, source: LineSource) -> None:
        lo, hi = hz / high, hz / low
        if lo < max_order:
            out.append(KnownLine(lo, hi, label, source))

    shafts = [s for s in speeds if s not in ("input", "output")]
    for name in shafts:
        for h in range(1, k.shaft_harmonics + 1):
            locked(h * speeds[name] / ref, f"{_times(h)}{name} shaft", "shaft")
    for stage, _, mesh, carrier in _stage_chain(machine, speeds):
        reach = 2 * stage.n_planets - 1 if isinstance(stage, PlanetaryStage) and carrier else 0
        for ell in range(1, k.stage_mesh_harmonics + 1):
            for shift in range(-reach, reach + 1):
                label = f"{_times(ell)}{stage.name} mesh" + (
                    f" {'+' if shift > 0 else '-'} {abs(shift)} f_c" if shift else "")
                locked((ell * mesh + shift * carrier) / ref, label, "stage mesh")
    if k.line_frequency_hz is not None:
        for h in range(1, k.line_harmonics + 1):
            fixed_hz(h * k.line_frequency_hz,
                     f"{_times(h)}line frequency ({k.line_frequency_hz:g} Hz)", "line frequency")
    for b in k.bearings:
        for h in range(1, b.harmonics + 1):
            if b.order is not None:
                locked(h * b.order * float(speeds[b.shaft] / ref), f"{_times(h)}{b.name}",
                       "bearing")
            else:
                fixed_hz(h * b.frequency_hz, f"{_times(h)}{b.name}", "bearing")
    return tuple(sorted(out, key=lambda line: line.order_lo))


def _times(h: int) -> str:
    return "" if h == 1 else f"{h}x "
