"""Kinematics of a simple planetary gear set: geometry checks, member speeds and sideband orders.

Sign convention. Positive rotation is the direction in which the carrier turns (the input member's
direction when the carrier is held). Planet position angles ``psi_i`` are measured from planet 1
*against* that direction, so that planet ``i`` reaches a fixed transducer ``psi_i / omega_c`` after
planet 1: the delay of the window of Eq. (16) of Inalpolat & Kahraman (2010).

References
----------
.. [1] M. Inalpolat, A. Kahraman, "A dynamic model to predict modulation sidebands of a planetary
   gear set having manufacturing errors", J. Sound Vib. 329 (2010) 371-393.
.. [2] M. Inalpolat, A. Kahraman, "A theoretical and experimental investigation of modulation
   sidebands of planetary gear sets", J. Sound Vib. 323 (2009) 677-696.
.. [3] R.G. Parker, J. Lin, "Mesh phasing relationships in planetary and epicyclic gears",
   J. Mech. Des. 126 (2004) 365-370.
"""

from __future__ import annotations

import math
import warnings
from enum import IntEnum
from fractions import Fraction
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from diagnostics.errors import InputError

FixedMember = Literal["ring", "sun", "carrier"]
Member = Literal["sun", "ring", "planet", "carrier"]
OrderReference = Literal["carrier", "input"]

#: Tolerance, in grid ticks of 2 pi/(Z_s + Z_r), within which a planet angle counts as on the grid.
#: Published angles are printed to three decimals (90.909 deg is 49.99995 ticks for 73/125).
ASSEMBLY_TOLERANCE_TICKS = 0.01


class GeometryWarning(UserWarning):
    """A gear set that is assemblable but unusual (profile shift, planet tips close)."""


class PhasingCategory(IntEnum):
    """The five planet phasing categories of Inalpolat & Kahraman (2009), Section 1 of [1]."""

    EQUALLY_SPACED_IN_PHASE = 1
    EQUALLY_SPACED_SEQUENTIALLY_PHASED = 2
    UNEQUALLY_SPACED_IN_PHASE = 3
    UNEQUALLY_SPACED_SEQUENTIALLY_PHASED = 4
    UNEQUALLY_SPACED_ARBITRARILY_PHASED = 5


#: Largest tooth count accepted: beyond any planetary stage built, and the mesh order (the
#: ring's or the sun's tooth count) sets the analysis band and the simulation's step.
MAX_TEETH = 1000
#: Most planets accepted: planetary stages carry 3-12; the model has 3(N+3) degrees of freedom
#: and the diagnosis one planet-pass window per planet, so an absurd N is refused, not computed.
MAX_PLANETS = 24


class GearSet(BaseModel):
    """A validated, immutable description of a simple planetary gear set.

    Parameters
    ----------
    sun_teeth, planet_teeth, ring_teeth : int
        Tooth counts ``Z_s``, ``Z_p``, ``Z_r``.
    planet_angles_deg : tuple of float
        Planet position angles ``psi_i`` in degrees, planet 1 at 0. Alternatively give
        ``n_planets`` for equally spaced planets. Angles are snapped to the exact assembly grid
        ``360/(Z_s + Z_r)`` deg, so 90.909 deg is stored as 90.90909... deg.
    fixed : {"ring", "sun", "carrier"}
        The member held by the housing.
    pressure_angle_deg : float
        Transverse operating pressure angle ``alpha`` (same for the sun and ring meshes).

    Raises
    ------
    InputError
        A planet off the assembly grid (the message names the planet and the nearest allowed
        angles), non-positive tooth counts, or an angle list that does not start at 0.
    """

    # Strict: "80" is not a tooth count. A TOML/JSON array is taken for the angle tuple.
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)

    sun_teeth: int = Field(gt=0, le=MAX_TEETH)
    planet_teeth: int = Field(gt=0, le=MAX_TEETH)
    ring_teeth: int = Field(gt=0, le=MAX_TEETH)
    planet_angles_deg: Annotated[tuple[float, ...], Field(strict=False, max_length=MAX_PLANETS)]
    fixed: FixedMember = "ring"
    pressure_angle_deg: float = Field(default=20.0, gt=0.0, lt=45.0)

    @model_validator(mode="before")
    @classmethod
    def _equally_spaced_from_count(cls, data: Any) -> Any:
        if not isinstance(data, dict) or "n_planets" not in data:
            return data
        data = dict(data)
        n = data.pop("n_planets")
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_PLANETS:
            raise InputError(f"n_planets = {n!r}: give a whole number of planets from 1 to "
                             f"{MAX_PLANETS}", "gearset.n_planets")
        z_s, z_r = data.get("sun_teeth"), data.get("ring_teeth")
        teeth_ok = all(isinstance(z, int) and 0 < z <= MAX_TEETH for z in (z_s, z_r))
        grid = z_s + z_r if teeth_ok else 0
        if teeth_ok and grid % n:
            raise InputError(
                f"{n} equally spaced planets need (Z_s + Z_r)/N to be a whole number, but "
                f"{grid}/{n} is not; use a planet count that divides {grid} or give "
                "planet_angles_deg on the 360/(Z_s+Z_r) grid", "gearset.n_planets")
        equal = tuple(360.0 * i / n for i in range(n))
        given = data.get("planet_angles_deg")
        if given is not None and not isinstance(given, (list, tuple)):
            raise InputError(f"planet_angles_deg = {given!r}: give a list of angles in degrees "
                             "(first 0), or only n_planets", "gearset.planet_angles_deg")
        if given is not None and not all(isinstance(a, int | float) and not isinstance(a, bool)
                                         for a in given):
            return data  # the field's own validation names the value that is not an angle
        if given is not None and (len(given) != n or not np.allclose(given, equal, atol=1e-3)):
            raise InputError(
                f"n_planets = {n} contradicts planet_angles_deg = {list(given)}: give one of them",
                "gearset",
            )
        data["planet_angles_deg"] = equal
        return data

    @model_validator(mode="after")
    def _check_assembly(self) -> GearSet:
        angles = self.planet_angles_deg
        if len(angles) < 1:
            raise InputError("give at least one planet angle", "gearset.planet_angles_deg")
        if abs(angles[0]) > 1e-9:
            raise InputError(
                f"the first planet angle is {angles[0]}: angles are measured from planet 1, "
                "so the list starts at 0", "gearset.planet_angles_deg")
        if any(b <= a for a, b in zip(angles, angles[1:], strict=False)) or angles[-1] >= 360.0:
            raise InputError(
                f"{list(angles)}: angles must increase strictly and stay below 360 deg",
                "gearset.planet_angles_deg")
        grid = self.sun_teeth + self.ring_teeth
        tick_deg = 360.0 / grid
        snapped = []
        for i, angle in enumerate(angles):
            ticks = angle / tick_deg
            nearest = round(ticks)
            if abs(ticks - nearest) > ASSEMBLY_TOLERANCE_TICKS:
                lo, hi = math.floor(ticks) * tick_deg, math.ceil(ticks) * tick_deg
                raise InputError(
                    f"planet {i + 1} at {angle:g} deg is not on the assembly grid of "
                    f"360/(Z_s+Z_r) = 360/{grid} = {tick_deg:.4f} deg; the nearest allowed angles "
                    f"are {lo:.3f} and {hi:.3f} deg", "gearset.planet_angles_deg")
            snapped.append(nearest * tick_deg)
        object.__setattr__(self, "planet_angles_deg", tuple(snapped))
        if self.ring_teeth != self.sun_teeth + 2 * self.planet_teeth:
            warnings.warn(
                f"Z_r = {self.ring_teeth} differs from Z_s + 2 Z_p = "
                f"{self.sun_teeth + 2 * self.planet_teeth}: standard gears would not mesh; "
                "accepted for profile-shifted sets", GeometryWarning, stacklevel=2)
        self._warn_if_tips_interfere()
        return self

    def _warn_if_tips_interfere(self) -> None:
        # Tip circle of a standard planet: (Z_p + 2) modules; centre distance (Z_s + Z_p)/2 modules.
        if self.n_planets < 2:
            return
        centre = (self.sun_teeth + self.planet_teeth) / 2.0
        gaps = np.diff(np.r_[self.planet_angles_rad, 2 * np.pi + self.planet_angles_rad[0]])
        chord = 2.0 * centre * np.sin(gaps.min() / 2.0)
        if chord <= self.planet_teeth + 2.0:
            warnings.warn(
                f"neighbouring planets {np.degrees(gaps.min()):.1f} deg apart: their tip circles "
                f"overlap (centre chord {chord:.1f} modules <= tip diameter "
                f"{self.planet_teeth + 2} modules)", GeometryWarning, stacklevel=3)

    # --- geometry -------------------------------------------------------------------------
    @property
    def n_planets(self) -> int:
        """Number of planets ``N``."""
        return len(self.planet_angles_deg)

    @property
    def planet_angles_rad(self) -> np.ndarray:
        """Planet position angles ``psi_i`` in radians (a fresh array)."""
        return np.radians(np.asarray(self.planet_angles_deg, dtype=float))

    @property
    def assembly_ticks(self) -> tuple[int, ...]:
        """Planet angles in whole steps of ``2 pi/(Z_s + Z_r)``."""
        grid = self.sun_teeth + self.ring_teeth
        return tuple(round(a * grid / 360.0) for a in self.planet_angles_deg)

    @property
    def equally_spaced(self) -> bool:
        """True when the planets sit at ``2 pi (i-1)/N``."""
        n = self.n_planets
        grid = self.sun_teeth + self.ring_teeth
        if grid % n:
            return False
        return all(t == i * grid // n for i, t in enumerate(self.assembly_ticks))

    @property
    def in_phase(self) -> bool:
        """True when every sun mesh (and so every ring mesh) is in phase: ``Z_s psi_i = 0 mod 2 pi``."""
        return all(f == 0.0 for f in self.sun_mesh_phase_fractions)

    @property
    def sun_mesh_phase_fractions(self) -> tuple[float, ...]:
        """Fractional parts of ``Z_s psi_i / 2 pi``: where each sun mesh is in its tooth cycle."""
        grid = self.sun_teeth + self.ring_teeth
        return tuple(((self.sun_teeth * t) % grid) / grid for t in self.assembly_ticks)

    @property
    def phasing_category(self) -> PhasingCategory:
        """Phasing category (i)-(v) of Inalpolat & Kahraman (2009).

        Sequential phasing of unequally spaced planets is taken to mean that every mesh phase
        ``Z_s psi_i / 2 pi`` is a whole multiple of ``1/N`` (as for equal spacing); any other
        unequal set is arbitrarily phased.
        """
        if self.equally_spaced:
            return (PhasingCategory.EQUALLY_SPACED_IN_PHASE if self.in_phase
                    else PhasingCategory.EQUALLY_SPACED_SEQUENTIALLY_PHASED)
        if self.in_phase:
            return PhasingCategory.UNEQUALLY_SPACED_IN_PHASE
        n = self.n_planets
        if all(abs(f * n - round(f * n)) < 1e-9 for f in self.sun_mesh_phase_fractions):
            return PhasingCategory.UNEQUALLY_SPACED_SEQUENTIALLY_PHASED
        return PhasingCategory.UNEQUALLY_SPACED_ARBITRARILY_PHASED

    # --- kinematics -----------------------------------------------------------------------
    @property
    def input_member(self) -> Member:
        """The driven-in member: the sun when ring or carrier is held, the ring when the sun is."""
        return "ring" if self.fixed == "sun" else "sun"

    @property
    def reference_shaft(self) -> Member:
        """The shaft a record is analysed in orders of: the carrier, or the input when it is held.

        The planet-pass grid and the families' fractional orders are defined per carrier
        revolution (:meth:`orders`); with the carrier held there is no planet pass and the input
        shaft's revolution is the natural unit.
        """
        return "carrier" if self.fixed != "carrier" else self.input_member

    def reference_orders(self) -> CharacteristicOrders:
        """Characteristic orders per revolution of the :attr:`reference_shaft`."""
        return self.orders("carrier" if self.reference_shaft == "carrier" else "input")

    def speed_ratios(self) -> dict[str, float]:
        """Absolute speed of each member per unit input speed (Willis relations).

        Returns
        -------
        dict
            ``{"sun", "ring", "carrier", "planet"}`` -> speed / input speed, signed (positive in
            the carrier's direction, or the input's when the carrier is held).
        """
        return {k: float(v) for k, v in self.exact_speed_ratios().items()}

    def exact_speed_ratios(self) -> dict[str, Fraction]:
        """:meth:`speed_ratios` as exact rationals (so that ``H_m = Z_r`` comes out as 140 and not
        139.99999999999997, and orders built on them stay exact)."""
        zs, zr, zp = self.sun_teeth, self.ring_teeth, self.planet_teeth
        if self.fixed == "ring":
            sun, ring = Fraction(1), Fraction(0)
            carrier = Fraction(zs, zs + zr)
        elif self.fixed == "sun":
            sun, ring = Fraction(0), Fraction(1)
            carrier = Fraction(zr, zs + zr)
        else:
            sun, carrier = Fraction(1), Fraction(0)
            ring = Fraction(-zs, zr)
        # Willis: (w_s - w_c) Z_s = -(w_r - w_c) Z_r = -(w_p - w_c) Z_p.
        planet = carrier - (sun - carrier) * Fraction(zs, zp)
        return {"sun": sun, "ring": ring, "carrier": carrier, "planet": planet}

    def mesh_order_of_input(self) -> float:
        """Mesh frequency per input rotation: ``f_m / f_in``."""
        r = self.exact_speed_ratios()
        return float(self.sun_teeth * abs(r["sun"] - r["carrier"]))

    def relative_rotation_signs(self) -> dict[str, int]:
        """Sign of each gear's rotation relative to the carrier, ``sign(w_j - w_c)``."""
        r = self.speed_ratios()
        return {j: (1 if r[j] - r["carrier"] > 0 else -1) for j in ("sun", "ring", "planet")}

    def orders(self, reference: OrderReference = "carrier") -> CharacteristicOrders:
        """Characteristic orders of the gear set.

        Parameters
        ----------
        reference : {"carrier", "input"}
            Orders per carrier revolution (the paper's ``H``) or per input-shaft revolution.

        Returns
        -------
        CharacteristicOrders
            ``mesh`` = ``H_m``, ``sun`` = ``H_s/c``, ``ring`` = ``H_r/c``, ``planet`` = ``H_p/c``
            (rotation of each gear relative to the carrier), ``planet_pass`` = ``N`` (carrier
            orders; ``N f_c / f_in`` in input orders).

        Notes
        -----
        With the ring fixed, ``H_m = Z_r``, ``H_s/c = Z_r/Z_s``, ``H_r/c = 1``, ``H_p/c = Z_r/Z_p``
        (Section 3 of [1]). Carrier orders are undefined when the carrier is held.
        """
        r = self.exact_speed_ratios()
        if reference == "carrier":
            if self.fixed == "carrier":
                raise InputError("carrier orders are undefined when the carrier is held; "
                                 "use input-shaft orders (reference='input')", "gearset.fixed")
            base = abs(r["carrier"])
        elif reference == "input":
            base = Fraction(1)
        else:
            raise InputError(f"unknown order reference {reference!r}: use 'carrier' or 'input'")
        mesh = self.sun_teeth * abs(r["sun"] - r["carrier"]) / base
        return CharacteristicOrders(
            mesh=float(mesh),
            sun=float(mesh / self.sun_teeth),
            ring=float(mesh / self.ring_teeth),
            planet=float(mesh / self.planet_teeth),
            planet_pass=float(self.n_planets * abs(r["carrier"]) / base),
            reference=reference,
        )

    def coinciding_families(self, max_order: int = 10) -> list[str]:
        """Sideband families that cannot be told apart on a carrier-order spectrum.

        Families ``H_m +/- n H_x/c (+ integer planet-pass shifts)`` are distinguished only by the
        fractional part of ``H_x/c``. Two members coincide when ``{frac(H_x/c), frac(-H_x/c)}``
        are equal; a member whose ``H_x/c`` is an integer coincides with the carrier-rotation grid;
        and FM sidebands of order ``p`` of a member land on integer orders when ``p H_x/c`` is an
        integer (``p <= max_order``).

        Returns
        -------
        list of str
            Human-readable statements, empty when all families are distinct.
        """
        if self.fixed == "carrier":
            return []
        o = self.orders("carrier")
        h = {"sun": o.sun, "ring": o.ring, "planet": o.planet}
        out: list[str] = []

        def frac(x: float) -> float:
            f = x - math.floor(x)
            return 0.0 if min(f, 1.0 - f) < 1e-9 else f

        members = list(h)
        for a_i, a in enumerate(members):
            fa = frac(h[a])
            for b in members[a_i + 1:]:
                fb = frac(h[b])
                if abs(fa - fb) < 1e-9 or abs(fa + fb - 1.0) < 1e-9:
                    out.append(f"{a} and {b} sideband families coincide (H_{a[0]}/c = {h[a]:.4f}, "
                               f"H_{b[0]}/c = {h[b]:.4f}: same fractional order)")
            if fa == 0.0:
                out.append(f"{a} sidebands (H_{a[0]}/c = {h[a]:g}) fall on the integer carrier-order "
                           "grid of the planet-pass lines")
                continue
            for p in range(2, max_order + 1):
                if frac(p * h[a]) == 0.0:
                    out.append(f"FM sidebands of order {p} of the {a} ({p} x {h[a]:.4f} = "
                               f"{p * h[a]:g}) land on integer carrier orders")
                    break
        return out


class CharacteristicOrders(BaseModel):
    """Characteristic orders of a gear set (see :meth:`GearSet.orders`)."""

    model_config = ConfigDict(frozen=True)

    mesh: float
    sun: float
    ring: float
    planet: float
    planet_pass: float
    reference: OrderReference = "carrier"

    def of(self, member: str) -> float:
        """Order of a member's rotation relative to the carrier (``"sun"``, ``"ring"``, ``"planet"``)."""
        if member not in ("sun", "ring", "planet"):
            raise InputError(f"unknown member {member!r}: use 'sun', 'ring' or 'planet'")
        return float(getattr(self, member))


class OperatingPoint(BaseModel):
    """Steady operating point: speed and load.

    Parameters
    ----------
    mesh_frequency_hz : float, optional
        Gear mesh frequency ``f_m``.
    input_speed_rpm : float, optional
        Speed of the input member (sun, or ring when the sun is held). Give exactly one.
    sun_torque_nm : float
        Torque carried by the sun gear ``T_s`` (N m).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)

    mesh_frequency_hz: float | None = Field(default=None, gt=0.0)
    input_speed_rpm: float | None = Field(default=None, gt=0.0)
    sun_torque_nm: float = Field(default=500.0, gt=0.0)

    @model_validator(mode="after")
    def _one_speed(self) -> OperatingPoint:
        if (self.mesh_frequency_hz is None) == (self.input_speed_rpm is None):
            raise InputError("give exactly one of mesh_frequency_hz or input_speed_rpm",
                             "operating")
        return self


class MemberSpeeds(BaseModel):
    """Absolute rotation frequencies of every member (Hz, signed) and the mesh frequency."""

    model_config = ConfigDict(frozen=True)

    sun_hz: float
    ring_hz: float
    carrier_hz: float
    planet_hz: float
    input_hz: float
    mesh_frequency_hz: float

    @property
    def carrier_period_s(self) -> float:
        """One carrier revolution ``T_c`` (s); infinite when the carrier is held."""
        return math.inf if self.carrier_hz == 0.0 else 1.0 / abs(self.carrier_hz)

    def relative_hz(self, member: str) -> float:
        """Rotation frequency of a gear relative to the carrier, ``f_m / Z_j`` (Hz, unsigned)."""
        return abs(getattr(self, f"{member}_hz") - self.carrier_hz)


def member_speeds(gearset: GearSet, operating: OperatingPoint) -> MemberSpeeds:
    """Member speeds from the mesh frequency or the input speed.

    Parameters
    ----------
    gearset : GearSet
    operating : OperatingPoint

    Returns
    -------
    MemberSpeeds
        Absolute speeds (Hz) satisfying ``f_m = Z_s|f_s - f_c| = Z_p|f_p - f_c| = Z_r|f_r - f_c|``
        (text after Eq. (9) of [1], corrected in docs/conventions.md).
    """
    per_input = gearset.mesh_order_of_input()
    if operating.mesh_frequency_hz is not None:
        f_in = operating.mesh_frequency_hz / per_input
    else:
        f_in = operating.input_speed_rpm / 60.0
    r = gearset.speed_ratios()
    return MemberSpeeds(
        sun_hz=r["sun"] * f_in, ring_hz=r["ring"] * f_in, carrier_hz=r["carrier"] * f_in,
        planet_hz=r["planet"] * f_in, input_hz=f_in, mesh_frequency_hz=per_input * f_in,
    )


#: Where a tachometer may sit (``[sensor] tachometer_shaft``): a member of the set, or
#: ``"input"`` (the driven-in member) or ``"output"`` (the other turning member).
TachometerShaft = Literal["sun", "ring", "planet", "carrier", "input", "output"]


def shaft_member(gearset: GearSet, shaft: str) -> Member:
    """The member a shaft name designates: ``"input"`` is the driven-in member
    (:attr:`GearSet.input_member`), ``"output"`` the other turning one (the carrier, or the ring
    when the carrier is held); a member names itself."""
    if shaft == "input":
        return gearset.input_member
    if shaft == "output":
        return "carrier" if gearset.fixed != "carrier" else "ring"
    return shaft  # type: ignore[return-value]


def tachometer_member(gearset: GearSet, shaft: str, where: str | None) -> Member:
    """The member a ``tachometer_shaft`` names (:func:`shaft_member`), refused when it does not
    turn: a held member gives no pulses.

    Raises
    ------
    InputError
        Named by ``where``, with the shafts that turn (:func:`turning_shafts`).
    """
    member = shaft_member(gearset, shaft)
    if gearset.speed_ratios()[member] != 0.0:
        return member
    held = (f"which is held in this set (gearset.fixed = {gearset.fixed!r})"
            if member == gearset.fixed else "which does not turn in this set")
    raise InputError(f"tachometer_shaft = {shaft!r} is the {member}, {held} and gives no "
                     f"pulses: put the tachometer on a shaft that turns, "
                     f"{', '.join(turning_shafts(gearset))}", where)


def turning_shafts(gearset: GearSet) -> list[str]:
    """The shaft names a tachometer of this set can sit on (its members that turn), in words:
    ``["\"input\" (the sun)", "\"output\" (the carrier)", "\"planet\""]`` for a ring-fixed set."""
    ratios = gearset.speed_ratios()
    names = {"input": gearset.input_member, "output": shaft_member(gearset, "output")}
    words = [f'"{name}" (the {member})' for name, member in names.items()]
    words += [f'"{m}"' for m in ("sun", "ring", "carrier", "planet")
              if m not in names.values() and ratios[m] != 0.0]
    return words
