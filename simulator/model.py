"""The lumped-parameter model of Eqs. (1)-(8): 3(N+3) degrees of freedom, any N and planet spacing.

Coordinates (Eq. 6b): ``Q = [q_c, q_r, q_s, q_p1, ..., q_pN]`` with ``q_j = (x_j, y_j, u_j)`` and
``u_j = r_j theta_j`` (base radius; carrier: planet-centre radius). The equations are written, as
in the paper, in a frame that turns with the carrier, without gyroscopic terms.

The relative mesh displacement of Eq. (1b) is ``p = g . Q + d(t)`` with a constant projection
(row) vector ``g`` and every excitation in ``d(t) = -e(t) + E_jp(t) - E_pj(t)``. The mesh force
``F = c dp/dt + k(t) p`` (Eq. 1a) acts on the coordinates as ``h F g`` (Eqs. 2a-2f), so the
stiffness contributions ``k g g^T`` reproduce the blocks of Eq. (6e) (with its erratum fixed:
the planet diagonal is ``k_cp + k_rp + k_sp``).

Model-frame angles. The printed equations place planet ``i`` at ``+psi_i`` counter-clockwise with
the sun driving counter-clockwise. In the ``physical`` convention planets are numbered against the
carrier rotation (so that Eq. (16) delays planet ``i`` by ``+psi_i``), which puts planet ``i`` at
``-psi_i`` in that frame; the ``paper`` convention keeps ``+psi_i`` as printed (``docs/conventions.md``).

Held member. Section 2.1 holds a member by "a large value" of its torsional support ``k_u``
(``held_member = "spring"``). ``held_member = "constraint"`` takes the limit ``k_u -> infinity``:
the member's rotation ``u`` is held at zero, so that coordinate is dropped from every matrix (its
row and column, with ``k_u`` itself) and the model keeps ``3(N+3) - 1`` coordinates, listed in
``LinearModel.coordinates``. The support mode (the held member turning against its stiff spring,
the highest natural frequency) disappears with it; every other mode converges to the constrained
one as ``O(1/k_u)``.

References
----------
Inalpolat & Kahraman (2010), Section 2.1; A. Kahraman, Mech. Mach. Theory 29 (1994) 1151-1165.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from diagnostics.errors import InputError
from diagnostics.kinematics import GearSet
from simulator.parameters import PhysicalParameters

CARRIER, RING, SUN = 0, 1, 2
X, Y, U = 0, 1, 2


def n_dof(n_planets: int) -> int:
    """Degrees of freedom ``3 (N + 3)``."""
    return 3 * (n_planets + 3)


def dof(member: int, axis: int) -> int:
    """Index of coordinate ``axis`` (x, y, u) of block ``member`` (0 c, 1 r, 2 s, 3+i planet i)."""
    return 3 * member + axis


def model_frame_angles(gearset: GearSet, convention: str = "physical") -> np.ndarray:
    """Planet angles in the frame of the printed equations (rad).

    Returns ``+psi_i`` for ``convention="paper"`` and ``-psi_i`` for ``"physical"``.
    """
    if convention not in ("physical", "paper"):
        raise InputError(f"unknown convention {convention!r}: use 'physical' or 'paper'",
                         "model.convention")
    psi = gearset.planet_angles_rad
    return psi if convention == "paper" else -psi


@dataclass(frozen=True)
class LinearModel:
    """Constant matrices and mesh geometry of Eq. (6a) for one gear set.

    Attributes
    ----------
    mass : ndarray, shape (n,)
        Diagonal of ``M`` (Eq. 6c), kg.
    bearing_stiffness : ndarray, shape (n, n)
        ``K_b`` (Eq. 7b) plus the carrier-planet couplings of Eqs. (4a)-(4e), N/m.
    bearing_damping : ndarray, shape (n, n)
        ``C_b`` plus the carrier-planet damping, N s/m.
    mesh_vectors : ndarray, shape (2N, n)
        Rows ``g`` of the sun meshes 1..N then the ring meshes 1..N (Eq. 1b).
    mean_mesh_stiffness : ndarray, shape (2N,)
        ``k_sp`` and ``k_rp`` (N/m).
    mesh_damping : ndarray, shape (2N,)
        ``c_sp``, ``c_rp`` from the damping ratio and the effective mass along each mesh (N s/m).
    static_load : ndarray, shape (n,)
        ``F-bar`` of Eq. (8a): the sun torque and the reaction that balances it on the free
        rigid-body rotation (N, in u units).
    model_angles_rad : ndarray, shape (N,)
        Planet angles in the model frame.
    coordinates : ndarray of int, shape (n,)
        Index in the full ``Q`` of Eq. (6b) (``3(N+3)`` entries, :func:`dof`) of each model
        coordinate: all of them for a held member on a spring, all but the held member's ``u``
        under the kinematic constraint.
    """

    mass: np.ndarray
    bearing_stiffness: np.ndarray
    bearing_damping: np.ndarray
    mesh_vectors: np.ndarray
    mean_mesh_stiffness: np.ndarray
    mesh_damping: np.ndarray
    static_load: np.ndarray
    model_angles_rad: np.ndarray
    coordinates: np.ndarray

    @property
    def n_planets(self) -> int:
        return self.model_angles_rad.size

    def index(self, full_dof: int) -> int:
        """Position in the model's coordinates of coordinate ``full_dof`` of the full ``Q``."""
        at = int(np.searchsorted(self.coordinates, full_dof))
        if at == self.coordinates.size or self.coordinates[at] != full_dof:
            raise ValueError(f"coordinate {full_dof} is held by the constraint")
        return at

    def full(self, q: np.ndarray) -> np.ndarray:
        """Model coordinates (first axis) placed in the full ``Q`` of Eq. (6b), zero where held."""
        out = np.zeros((n_dof(self.n_planets),) + q.shape[1:], dtype=q.dtype)
        out[self.coordinates] = q
        return out

    def stiffness(self, mesh_stiffness: np.ndarray | None = None) -> np.ndarray:
        """``K(t) + K_b`` for given mesh stiffnesses (default: the mean), Eq. (6e)."""
        k = self.mean_mesh_stiffness if mesh_stiffness is None else mesh_stiffness
        g = self.mesh_vectors
        return self.bearing_stiffness + (g.T * k) @ g

    def damping(self) -> np.ndarray:
        """``C + C_b`` (Eq. 6d)."""
        g = self.mesh_vectors
        return self.bearing_damping + (g.T * self.mesh_damping) @ g

    def rigid_body_modes(self, rtol: float = 1e-9) -> np.ndarray:
        """Orthonormal (mass-weighted) basis of the zero-stiffness subspace, shape (n, r)."""
        k = self.stiffness()
        m_half = 1.0 / np.sqrt(self.mass)
        w, v = np.linalg.eigh(m_half[:, None] * k * m_half[None, :])
        zero = w < rtol * np.abs(w).max()
        return m_half[:, None] * v[:, zero]


def mesh_vectors(angles: np.ndarray, alpha_s: float, alpha_r: float) -> np.ndarray:
    """Projection rows ``g`` of Eq. (1b) for the sun meshes then the ring meshes.

    ``p_spi = (y_s - y_pi) cos psi_si - (x_s - x_pi) sin psi_si - u_s - u_pi`` with
    ``psi_si = psi_i - alpha_s``; ``p_rpi`` likewise with ``psi_ri = psi_i + alpha_r`` and
    ``delta_r = -1`` (so ``+u_pi``).
    """
    n = angles.size
    g = np.zeros((2 * n, n_dof(n)))
    for i, psi in enumerate(angles):
        planet = 3 + i
        for row, central, a, delta in ((i, SUN, psi - alpha_s, 1.0),
                                       (n + i, RING, psi + alpha_r, -1.0)):
            g[row, dof(central, X)] = -np.sin(a)
            g[row, dof(central, Y)] = np.cos(a)
            g[row, dof(central, U)] = -1.0
            g[row, dof(planet, X)] = np.sin(a)
            g[row, dof(planet, Y)] = -np.cos(a)
            g[row, dof(planet, U)] = -delta
    return g


def _carrier_planet(angles: np.ndarray, k_pin: float) -> np.ndarray:
    """Stiffness of the planet pins on the carrier, Eqs. (4a)-(4e) (N/m)."""
    n = angles.size
    k = np.zeros((n_dof(n), n_dof(n)))
    for i, psi in enumerate(angles):
        planet = 3 + i
        # Spring stretch along x: x_c + sin(psi) u_c - x_p; along y: y_c - cos(psi) u_c - y_p.
        for axis, lever in ((X, np.sin(psi)), (Y, -np.cos(psi))):
            v = np.zeros(n_dof(n))
            v[dof(CARRIER, axis)] = 1.0
            v[dof(CARRIER, U)] = lever
            v[dof(planet, axis)] = -1.0
            k += k_pin * np.outer(v, v)
    return k


def build_linear_model(gearset: GearSet, params: PhysicalParameters,
                       convention: str = "physical") -> LinearModel:
    """Assemble the constant parts of Eq. (6a) for any N and planet angles.

    Parameters
    ----------
    gearset : GearSet
    params : PhysicalParameters
    convention : {"physical", "paper"}
        Which model-frame angles to use (see the module docstring).

    Returns
    -------
    LinearModel
        With ``params.held_member = "constraint"``, the rotation of ``gearset.fixed`` is removed
        (``3(N+3) - 1`` coordinates; see the module docstring).

    Raises
    ------
    InputError
        When the supports leave the gear set without a static equilibrium (the sun torque has a
        component along a free rigid-body motion that no reaction can balance).
    """
    angles = model_frame_angles(gearset, convention)
    n = angles.size
    alpha = np.radians(gearset.pressure_angle_deg)
    nd = n_dof(n)
    mass = np.zeros(nd)
    k_b = np.zeros((nd, nd))
    c_b = np.zeros((nd, nd))
    for block, name in ((CARRIER, "carrier"), (RING, "ring"), (SUN, "sun")):
        m = params.member(name)
        axis_mass = (m.mass_kg, m.mass_kg, m.inertia_over_r2_kg)
        for axis in (X, Y, U):
            d = dof(block, axis)
            mass[d] = axis_mass[axis]
            k = m.bearing_stiffness_n_per_m[axis]
            k_b[d, d] = k
            c_b[d, d] = 2.0 * m.bearing_damping_ratio * np.sqrt(k * axis_mass[axis])
    planet = params.planet
    for i in range(n):
        for axis, value in ((X, planet.mass_kg), (Y, planet.mass_kg),
                            (U, planet.inertia_over_r2_kg)):
            mass[dof(3 + i, axis)] = value
    k_pin = planet.bearing_stiffness_n_per_m[0]
    if abs(planet.bearing_stiffness_n_per_m[1] - k_pin) > 1e-9 * max(k_pin, 1.0):
        raise InputError("the planet pin bearing is isotropic in this model: give kx = ky",
                         "physics.planet.bearing_stiffness_n_per_m")
    k_cp = _carrier_planet(angles, k_pin)
    # Pin damping from the planet's translational mass (the lighter body on the spring).
    c_cp = _carrier_planet(angles, 2.0 * planet.bearing_damping_ratio * np.sqrt(k_pin * planet.mass_kg))
    g = mesh_vectors(angles, alpha, alpha)
    k_mean = np.r_[np.full(n, params.mesh_stiffness_sp_n_per_m),
                   np.full(n, params.mesh_stiffness_rp_n_per_m)]
    # Effective mass along each mesh: the torsional masses of its two gears in series; a held
    # ring counts as infinitely heavy.
    m_p = planet.inertia_over_r2_kg
    m_s = params.sun.inertia_over_r2_kg
    m_r = params.ring.inertia_over_r2_kg
    m_sp = m_s * m_p / (m_s + m_p)
    m_rp = m_p if gearset.fixed == "ring" else m_r * m_p / (m_r + m_p)
    c_mesh = 2.0 * params.mesh_damping_ratio * np.sqrt(
        k_mean * np.r_[np.full(n, m_sp), np.full(n, m_rp)])
    keep = np.arange(nd)
    if params.held_member == "constraint":
        held = dof({"carrier": CARRIER, "ring": RING, "sun": SUN}[gearset.fixed], U)
        keep = np.delete(keep, held)
    k_lin = (k_b + k_cp)[np.ix_(keep, keep)]
    c_lin = (c_b + c_cp)[np.ix_(keep, keep)]
    model = LinearModel(mass=mass[keep], bearing_stiffness=k_lin, bearing_damping=c_lin,
                        mesh_vectors=g[:, keep], mean_mesh_stiffness=k_mean, mesh_damping=c_mesh,
                        static_load=np.zeros(keep.size), model_angles_rad=angles,
                        coordinates=keep)
    load = _static_load(model, gearset, params)
    return LinearModel(**{**model.__dict__, "static_load": load})


def static_mesh_force_n(gearset: GearSet, params: PhysicalParameters, sun_torque_nm: float) -> float:
    """Mean mesh force of each sun-planet mesh with equal load sharing: ``T_s / (N r_bs)`` (N)."""
    return sun_torque_nm / (gearset.n_planets * params.sun.base_radius_m)


def _static_load(model: LinearModel, gearset: GearSet, params: PhysicalParameters) -> np.ndarray:
    """Unit-torque load pattern ``F-bar`` (Eq. 8a) for ``T_s = 1 N m``.

    The driven member (the sun, or the ring when the sun is held) carries ``-T_s/r_bs`` on its
    ``u`` (the direction that closes the meshes in the printed sign convention); the remaining
    free member takes the reaction that makes the load orthogonal to every free rigid-body motion,
    so a static equilibrium exists and the rigid-body mode is not driven.
    """
    nd = model.mass.size
    load = np.zeros(nd)
    # Static equilibrium puts T_s/(N r_bs) on every sun mesh and the same on every ring mesh
    # (planet torque balance). The driven member takes that load; with the sun held, the ring
    # drives (Eq. 2c for the ring: -sum F_rp = f_ur) and the sun's support reacts.
    driven = RING if gearset.fixed == "sun" else SUN
    load[model.index(dof(driven, U))] = -1.0 / params.sun.base_radius_m
    rigid = model.rigid_body_modes()
    if rigid.shape[1] == 0:
        return load
    reactions = [model.index(dof({"ring": CARRIER, "sun": CARRIER, "carrier": RING}[gearset.fixed],
                                 U))]
    a = rigid[reactions, :].T  # (r, m)
    b = -(rigid.T @ load)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    load[reactions] += sol
    if np.abs(rigid.T @ load).max() > 1e-9 * np.abs(load).max():
        raise InputError(
            f"{rigid.shape[1]} free rigid-body motions cannot all be balanced: hold the "
            f"{gearset.fixed} (give it a torsional bearing_stiffness_n_per_m ku > 0) or support "
            "the other members", "physics")
    return load
