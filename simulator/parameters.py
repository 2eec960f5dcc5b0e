"""Physical parameters of the lumped model: masses, inertias, radii, stiffnesses and damping.

The paper (Inalpolat & Kahraman 2010, Section 3) gives mesh stiffnesses and transmission errors but
no masses, inertias, bearings or damping, and its Table 1 does not fit the 80/30/140 example set
(see the conventions, docs/conventions.md). The defaults here are therefore derived:

* masses and inertias of steel bodies (density 7850 kg/m^3, :func:`steel_geometry`) sized from
  the tooth counts, a module and a face width;
* the module (2.5 mm), face width (50 mm) and radial bearing stiffnesses fitted together
  (``bench/fit_bearings.py``, bounded to a transmission-sized set: module 1.5-2.5 mm, width
  20-50 mm) so that the first five distinct natural frequencies of the example set come close to
  the paper's 982, 2484, 2629, 5088 and 5101 Hz (982.0, 2484.0, 2725.3, 4957.3, 5101.0 Hz);
* a held member gets ``HELD_TORSIONAL_STIFFNESS_N_PER_M`` about its axis (Section 2.1: "a large
  value representing the stiffness of the holding structure"); free members get zero.

All coordinates are ``u = r_b theta`` with ``r_b`` the base radius (carrier: the planet-centre
radius), so inertias enter as ``J / r_b^2`` in kg (Eq. 2c).
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict

from diagnostics.errors import InputError
from diagnostics.kinematics import GearSet
from simulator.scenario import HeldMember, MemberPhysics, PhysicsSection

STEEL_DENSITY_KG_M3 = 7850.0
DEFAULT_MODULE_MM = 2.5
DEFAULT_FACE_WIDTH_MM = 50.0

#: Paper, Section 3: mean mesh stiffnesses and first-harmonic amplitudes (dimensional; see
#: docs/conventions.md).
PAPER_MESH_STIFFNESS_SP_N_PER_M = 5.2e8
PAPER_MESH_STIFFNESS_RP_N_PER_M = 5.5e8
PAPER_MESH_STIFFNESS_VARIATION_SP_N_PER_M = 17.5e6
PAPER_MESH_STIFFNESS_VARIATION_RP_N_PER_M = 18.6e6
PAPER_TRANSMISSION_ERROR_SP_UM = 0.5
PAPER_TRANSMISSION_ERROR_RP_UM = 0.16

#: Holding structure of the fixed member about its axis (u = r theta units). 20x the summed mesh
#: stiffness of four planets: stiff enough to be "held", soft enough not to set the time step alone.
HELD_TORSIONAL_STIFFNESS_N_PER_M = 5.0e10

#: How the held member is held when ``[physics] held_member`` is not given. The kinematic
#: constraint (the limit k_u -> infinity) was checked against this spring on the paper's cases
#: (tests/simulator/test_constraint.py, bench/constraint.py): the first rotational mode moves by
#: 1.2 % (2725.3 -> 2758.5 Hz for 80/30/140), over the 0.1 % the constraint had to meet to become
#: the default, and the mesh forces by up to 3.3e-3 of their swing (bound 1e-3).
DEFAULT_HELD_MEMBER: HeldMember = "spring"

#: Fitted radial bearing stiffnesses (N/m); see bench/fit_bearings.py and the table in docs/model.md.
DEFAULT_BEARING_STIFFNESS_N_PER_M = {
    "sun": 1.96e8,
    "ring": 1.46e10,
    "carrier": 3.43e9,
    "planet": 2.53e9,
}
DEFAULT_MESH_DAMPING_RATIO = 0.05
DEFAULT_BEARING_DAMPING_RATIO = 0.02

#: Higher mesh harmonics, when only the first is given: amplitude of harmonic l = first / l^2.
HARMONIC_DECAY_EXPONENT = 2.0


class MemberParameters(BaseModel):
    """Resolved parameters of one member (SI units).

    Attributes
    ----------
    mass_kg : float
    inertia_over_r2_kg : float
        ``J / r_b^2`` (kg), the mass equivalent of rotation in ``u = r_b theta`` coordinates.
    base_radius_m : float
        Base radius (carrier: radius of the planet-centre circle).
    bearing_stiffness_n_per_m : tuple
        ``(k_x, k_y, k_u)``; for the planet, its pin bearing on the carrier (``k_u`` unused).
    bearing_damping_ratio : float
    """

    model_config = ConfigDict(frozen=True)

    mass_kg: float
    inertia_over_r2_kg: float
    base_radius_m: float
    bearing_stiffness_n_per_m: tuple[float, float, float]
    bearing_damping_ratio: float


class PhysicalParameters(BaseModel):
    """Every number the equations of motion (6a) need besides the gear set and the faults.

    Stiffness variations and transmission errors are tuples, one value per mesh harmonic.
    ``held_member`` is ``"spring"`` (the held member's torsional ``k_u`` of Eq. 7b) or
    ``"constraint"`` (its rotation removed, ``u = 0``; see :func:`simulator.model.build_linear_model`).
    """

    model_config = ConfigDict(frozen=True)

    sun: MemberParameters
    ring: MemberParameters
    carrier: MemberParameters
    planet: MemberParameters
    mesh_stiffness_sp_n_per_m: float
    mesh_stiffness_rp_n_per_m: float
    mesh_stiffness_variation_sp_n_per_m: tuple[float, ...]
    mesh_stiffness_variation_rp_n_per_m: tuple[float, ...]
    transmission_error_sp_m: tuple[float, ...]
    transmission_error_rp_m: tuple[float, ...]
    mesh_damping_ratio: float
    held_member: HeldMember = "spring"

    def member(self, name: str) -> MemberParameters:
        """Parameters of ``"sun"``, ``"ring"``, ``"carrier"`` or ``"planet"``."""
        return getattr(self, name)


def _disk(outer_m: float, inner_m: float, width_m: float) -> tuple[float, float]:
    """Mass (kg) and polar inertia (kg m^2) of a steel annulus."""
    mass = STEEL_DENSITY_KG_M3 * math.pi * (outer_m**2 - inner_m**2) * width_m
    return mass, 0.5 * mass * (outer_m**2 + inner_m**2)


def steel_geometry(gearset: GearSet, module_m: float, face_width_m: float) -> dict[str, dict]:
    """Plausible steel bodies for a gear set: mass, inertia and base radius of each member.

    Sun: disk to the pitch circle with a bore of 0.3 pitch radius. Planet: disk with a bore of 0.45
    pitch radius for its needle bearing. Ring: rim from the pitch circle out by 5 modules. Carrier:
    two side plates of a quarter face width each, out to the planet-centre radius plus 0.6 planet
    pitch radius, with a central bore of 0.2 of that radius.
    """
    alpha = math.radians(gearset.pressure_angle_deg)
    r_s = gearset.sun_teeth * module_m / 2.0
    r_p = gearset.planet_teeth * module_m / 2.0
    r_r = gearset.ring_teeth * module_m / 2.0
    r_c = r_s + r_p
    m_s, j_s = _disk(r_s, 0.3 * r_s, face_width_m)
    m_p, j_p = _disk(r_p, 0.45 * r_p, face_width_m)
    m_r, j_r = _disk(r_r + 5.0 * module_m, r_r, face_width_m)
    plate = r_c + 0.6 * r_p
    m_c, j_c = _disk(plate, 0.2 * plate, 0.5 * face_width_m)
    return {
        "sun": {"mass_kg": m_s, "inertia_kg_m2": j_s, "base_radius_m": r_s * math.cos(alpha)},
        "planet": {"mass_kg": m_p, "inertia_kg_m2": j_p, "base_radius_m": r_p * math.cos(alpha)},
        "ring": {"mass_kg": m_r, "inertia_kg_m2": j_r, "base_radius_m": r_r * math.cos(alpha)},
        "carrier": {"mass_kg": m_c, "inertia_kg_m2": j_c, "base_radius_m": r_c},
    }


def _per_harmonic(value: float | tuple[float, ...], harmonics: int, scale: float,
                  key: str) -> tuple[float, ...]:
    if isinstance(value, tuple):
        if len(value) != harmonics:
            raise InputError(f"{len(value)} values for {harmonics} mesh harmonics: give one "
                             f"number (first harmonic) or {harmonics} values", f"physics.{key}")
        return tuple(v * scale for v in value)
    return tuple(value * scale / (ell**HARMONIC_DECAY_EXPONENT) for ell in range(1, harmonics + 1))


def _check_positive_stiffness(params: PhysicalParameters, mesh: str) -> None:
    """The mesh stiffness ``k-bar + sum_l k^(l) sin(...)`` (Eq. 13) must stay positive.

    Its lowest value is ``k-bar - sum_l |k^(l)|``: a larger variation makes a spring that pushes
    the teeth apart, and the record then holds accelerations of ~1e7 m/s^2 from an unstable model.
    """
    mean = getattr(params, f"mesh_stiffness_{mesh}_n_per_m")
    key = f"mesh_stiffness_variation_{mesh}_n_per_m"
    swing = sum(abs(v) for v in getattr(params, key))
    if swing >= mean:
        raise InputError(
            f"the variation {swing:.4g} N/m (sum over the harmonics) is not smaller than the mean "
            f"{mean:.4g} N/m of mesh_stiffness_{mesh}_n_per_m, so the mesh stiffness would turn "
            f"negative; give a variation below {mean:.4g} N/m (the paper's are 3.4 % of the "
            "mean)", f"physics.{key}")


def resolve_physics(gearset: GearSet, physics: PhysicsSection | None = None,
                    harmonics: int = 1) -> PhysicalParameters:
    """Default parameters for ``gearset`` with the overrides of a ``[physics]`` table applied.

    Parameters
    ----------
    gearset : GearSet
    physics : PhysicsSection, optional
        The scenario's ``[physics]`` table; missing keys take the documented defaults.
    harmonics : int
        Mesh harmonics ``L``: lengths of the per-harmonic tuples.

    Returns
    -------
    PhysicalParameters

    Raises
    ------
    InputError
        A per-harmonic list of the wrong length, or a stiffness variation that is not smaller
        than its mean (the stiffness would turn negative).
    """
    physics = physics or PhysicsSection()
    module_m = (physics.module_mm or DEFAULT_MODULE_MM) * 1e-3
    width_m = (physics.face_width_mm or DEFAULT_FACE_WIDTH_MM) * 1e-3
    geometry = steel_geometry(gearset, module_m, width_m)
    members = {}
    for name in ("sun", "ring", "carrier", "planet"):
        over: MemberPhysics = getattr(physics, name) or MemberPhysics()
        g = geometry[name]
        radius = over.base_radius_m or g["base_radius_m"]
        if over.inertia_over_r2_kg is not None:
            j_over_r2 = over.inertia_over_r2_kg
        else:
            j_over_r2 = (over.inertia_kg_m2 or g["inertia_kg_m2"]) / radius**2
        k_radial = DEFAULT_BEARING_STIFFNESS_N_PER_M[name]
        k_torsion = HELD_TORSIONAL_STIFFNESS_N_PER_M if name == gearset.fixed else 0.0
        stiffness = over.bearing_stiffness_n_per_m or (k_radial, k_radial, k_torsion)
        members[name] = MemberParameters(
            mass_kg=over.mass_kg or g["mass_kg"],
            inertia_over_r2_kg=j_over_r2,
            base_radius_m=radius,
            bearing_stiffness_n_per_m=tuple(float(k) for k in stiffness),
            bearing_damping_ratio=(DEFAULT_BEARING_DAMPING_RATIO
                                   if over.bearing_damping_ratio is None
                                   else over.bearing_damping_ratio),
        )

    def pick(value: object, default: object) -> object:
        return default if value is None else value

    params = PhysicalParameters(
        **members,
        mesh_stiffness_sp_n_per_m=pick(physics.mesh_stiffness_sp_n_per_m,
                                       PAPER_MESH_STIFFNESS_SP_N_PER_M),
        mesh_stiffness_rp_n_per_m=pick(physics.mesh_stiffness_rp_n_per_m,
                                       PAPER_MESH_STIFFNESS_RP_N_PER_M),
        mesh_stiffness_variation_sp_n_per_m=_per_harmonic(
            pick(physics.mesh_stiffness_variation_sp_n_per_m,
                 PAPER_MESH_STIFFNESS_VARIATION_SP_N_PER_M),
            harmonics, 1.0, "mesh_stiffness_variation_sp_n_per_m"),
        mesh_stiffness_variation_rp_n_per_m=_per_harmonic(
            pick(physics.mesh_stiffness_variation_rp_n_per_m,
                 PAPER_MESH_STIFFNESS_VARIATION_RP_N_PER_M),
            harmonics, 1.0, "mesh_stiffness_variation_rp_n_per_m"),
        transmission_error_sp_m=_per_harmonic(
            pick(physics.transmission_error_sp_um, PAPER_TRANSMISSION_ERROR_SP_UM),
            harmonics, 1e-6, "transmission_error_sp_um"),
        transmission_error_rp_m=_per_harmonic(
            pick(physics.transmission_error_rp_um, PAPER_TRANSMISSION_ERROR_RP_UM),
            harmonics, 1e-6, "transmission_error_rp_um"),
        mesh_damping_ratio=pick(physics.mesh_damping_ratio, DEFAULT_MESH_DAMPING_RATIO),
        held_member=pick(physics.held_member, DEFAULT_HELD_MEMBER),
    )
    for mesh in ("sp", "rp"):
        _check_positive_stiffness(params, mesh)
    return params
