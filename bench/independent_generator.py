"""Fixed-sensor planetary-gearbox records from a kinematic window model, apart from the simulator.

The measuring instrument of issue 11 (item 5): records the project did not make. This module
shares no code with ``simulator`` or ``diagnostics`` (it imports numpy and scipy only); every
convention below is derived here from the gear kinematics and the contract's planet numbering
(``/work/shared/contract/README.md``, ``[gearset] planet_angles_deg`` and ``[sensor]
planet1_offset_deg``), not read from the project's code.

Model (the physically consistent kinematic window model; Inalpolat & Kahraman 2010 [1]_,
Eqs. 16-18, with the phase corrections of McFadden & Smith [2]_)
------------------------------------------------------------------------------------------------
Angles are carrier angles ``theta`` (rad), the carrier turning in the positive sense, ``theta = 0``
at a tachometer pulse. The fixed sensor records

    a(theta) = sum_i W_i(theta) sum_j S_j [1 + a_ij(theta)] sum_l A_jl cos(l [Phi_ij(theta)
               + p_ij(theta)] + phi_jl)                                                    (1)

over planets ``i``, meshes ``j`` (sun-planet, ring-planet) and mesh harmonics ``l = 1..L``:

* Planet numbering (contract). Planets are numbered in the order they pass the fixed sensor;
  ``psi_i`` is the carrier rotation between planet 1 and planet ``i`` passing the same point, so
  planet ``i`` sits ``psi_i`` *behind* planet 1 (position angle ``alpha_i = alpha_1 - psi_i``).
  The assembly condition puts every ``psi_i`` on the grid ``2 pi / (Z_s + Z_r)``.
* Window (Eq. 16, physical form). ``W_i(theta) = w(theta - theta_1 - psi_i)`` with the Hann bump
  ``w(x) = 1/2 - 1/2 cos(2 pi x / T)`` for ``x mod 2 pi`` in ``[0, T)``, ``T = 2 pi / N`` (times an
  optional width factor), zero elsewhere: planet 1 *enters the sensor's view* at the carrier
  angle ``theta_1 = planet1_offset_deg`` after the pulse, planet ``i`` at ``theta_1 + psi_i``.
  This is the definition the project's diagnosis uses for the planet-separated signals
  (``a = 2 pi (theta - offset) - psi`` in view for ``a`` in ``[0, 2 pi/N)``).
* Kinematics (Willis). With gear ``g`` turning ``rho_g theta`` relative to the carrier:
  ring fixed: ``rho_r = -1``, ``rho_s = Z_r/Z_s``, ``rho_p = -Z_r/Z_p`` and the mesh order
  ``H_m = Z_r``; sun fixed: ``rho_s = -1``, ``rho_r = Z_s/Z_r``, ``rho_p = Z_s/Z_p``, ``H_m = Z_s``
  (``|rho_g| Z_g = H_m`` for every gear). The sun's absolute speed with the ring fixed is
  ``1 + Z_r/Z_s`` carrier orders.
* Mesh phase. The contact of planet ``i`` with gear ``g`` sweeps gear ``g``'s teeth at the
  position angle ``theta + alpha_i``, i.e. ``Z_g (theta + alpha_i - theta_g)`` tooth pitches;
  written with a positive mesh rate this is ``Phi_ig = H_m theta + sgn(rho_g) Z_g psi_i + gamma_g``:
  ``-Z_r psi_i`` on the ring mesh and ``+Z_s psi_i`` on the sun mesh with the ring fixed (the two
  are equal modulo ``2 pi`` on the assembly grid). ``gamma_ring = 0``, ``gamma_sun`` is the
  sun-to-ring mesh phase of the machine.
* Run-outs (amplitude ``a_ij`` and phase ``p_ij`` modulation, radians of mesh phase at ``l = 1``):
  an eccentric sun or ring (gear ``x``) pushes on planet ``i``'s ``x`` mesh with the cosine of the
  angle between its eccentricity (``theta + rho_x theta + epsilon``) and the planet
  (``theta + alpha_i``): ``arg = rho_x theta + psi_i + epsilon``, on every planet's ``x`` mesh and on
  no other mesh. A held member (``rho_x = -1``) thus modulates at one carrier order, on the
  whole-order grid. An eccentric planet ``p`` modulates its own sun mesh with
  ``arg = rho_p theta + epsilon`` and its ring mesh half a turn later (``+ pi``: the ring mesh is on
  the other side of the planet); in the ``"torque"`` variant the other planets' meshes take the
  opposite load change, ``-a/(N - 1)`` each (the torque on the carrier is balanced), amplitude
  only.

Spectrum. In the carrier-angle domain (1) is an exact sum of lines at orders
``l H_m + k + n rho_x`` (``k`` a window harmonic, ``n`` a modulation sideband), with complex
amplitudes that follow from the window's Fourier coefficients (:func:`window_coefficients`)
and ``J_n(l beta) + (m/2) (J_{n-1}(l beta) + J_{n+1}(l beta))`` for AM depth ``m`` and PM index
``beta``. :func:`line_spectrum` gives them; speed drift changes only the time-to-angle map, never
these lines.

Noise, SNR and the ideal detector
---------------------------------
White Gaussian noise of standard deviation ``sigma``. Broadband SNR (the drawn one):
``20 log10(rms(a) / sigma)``, ``rms`` of the noise-free record without its mean. Per-bin noise:
a line of complex amplitude ``X`` (one-sided, ``a = 2 Re(X e^{i h theta})``) estimated from ``M``
samples stands ``|X|^2 M / sigma^2`` over the noise in its bin (the variance of a noise-only
complex amplitude is ``sigma^2 / M``); ``M`` is the number of samples in the whole carrier
revolutions of the record. The ideal detector's figures (:func:`ideal_detector`) are, in dB over
that per-bin noise, the strongest fault line and the fault family's summed power, from the
exact spectrum of the noise-free record: the lines by which the faulty machine differs from the
same machine healthy (off the whole-order grid for a rotating member; every changed grid line
for a held member, against the noise of the record and of its baseline together).

References
----------
.. [1] M. Inalpolat, A. Kahraman, "A dynamic model to predict modulation sidebands of a planetary
   gear set having manufacturing errors", J. Sound Vib. 329 (2010) 371-393.
.. [2] P.D. McFadden, J.D. Smith, "An explanation for the asymmetry of the modulation sidebands
   about the tooth meshing frequency in epicyclic gear vibration", Proc. IMechE 199 (1985) 65-70.
.. [3] P.D. McFadden, "A technique for calculating the time domain averages of the vibration of
   the individual planet gears and the sun gear in an epicyclic gearbox", J. Sound Vib. 144
   (1991) 163-172.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
from scipy.special import jv

GEARS = ("ring", "sun")
MEMBERS = ("sun", "ring", "planet")
#: Window harmonics kept in the line spectrum: |c_k| ~ N^2 / (2 pi k^3), 120 dB under c_0 at 300.
WINDOW_HARMONICS = 300
#: Tachometer pulse: 5 V, high for 5 % of a revolution, logistic edges of about four samples.
TACHO_HIGH_V = 5.0
TACHO_DUTY = 0.05
TACHO_EDGE_SAMPLES = 1.0
TACHO_NOISE_V = 0.01
#: Column header of the project's CSV recordings (contract, "Recordings").
CSV_HEADER = "time_s,acceleration_m_s2,tachometer_v"


# ------------------------------------------------------------------------------------------------
# gear set and kinematics
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlanetarySet:
    """A simple planetary set: tooth counts, planet positions on the assembly grid, held member.

    Parameters
    ----------
    sun_teeth, planet_teeth, ring_teeth : int
        ``Z_s``, ``Z_p``, ``Z_r``; standard gears, ``Z_r = Z_s + 2 Z_p`` (checked).
    planet_ticks : tuple of int
        Planet angles ``psi_i`` in steps of the assembly grid ``2 pi / (Z_s + Z_r)``, first 0,
        increasing (planets numbered in the order they pass a fixed sensor).
    fixed : {"ring", "sun"}
        The held member; the carrier is the output, the other central gear the input.
    """

    sun_teeth: int
    planet_teeth: int
    ring_teeth: int
    planet_ticks: tuple[int, ...]
    fixed: str = "ring"

    def __post_init__(self) -> None:
        for name in ("sun_teeth", "planet_teeth", "ring_teeth"):
            value = getattr(self, name)
            if not isinstance(value, int | np.integer) or value < 3:
                raise ValueError(f"{name} = {value!r}: give a whole number of teeth >= 3")
        if self.ring_teeth != self.sun_teeth + 2 * self.planet_teeth:
            raise ValueError(f"ring_teeth = {self.ring_teeth}: standard gears need Z_r = Z_s + 2 Z_p"
                             f" = {self.sun_teeth + 2 * self.planet_teeth}")
        if self.fixed not in GEARS:
            raise ValueError(f"fixed = {self.fixed!r}: use 'ring' or 'sun'")
        ticks = tuple(int(t) for t in self.planet_ticks)
        if not ticks or ticks[0] != 0 or any(b <= a for a, b in zip(ticks, ticks[1:], strict=False)) \
                or ticks[-1] >= self.grid:
            raise ValueError(f"planet_ticks = {ticks}: give increasing grid steps from 0, below "
                             f"Z_s + Z_r = {self.grid}")
        object.__setattr__(self, "planet_ticks", ticks)

    @classmethod
    def from_angles(cls, sun_teeth: int, planet_teeth: int, ring_teeth: int,
                    planet_angles_deg: list[float], fixed: str = "ring") -> PlanetarySet:
        """The set with planets at the given angles (deg), which must lie on the assembly grid."""
        grid = sun_teeth + ring_teeth
        ticks = []
        for i, angle in enumerate(planet_angles_deg):
            t = angle * grid / 360.0
            if abs(t - round(t)) > 1e-6:
                lo, hi = math.floor(t) * 360.0 / grid, math.ceil(t) * 360.0 / grid
                raise ValueError(f"planet {i + 1} at {angle:g} deg is off the assembly grid of "
                                 f"360/(Z_s+Z_r) = 360/{grid} deg; the nearest allowed angles are "
                                 f"{lo:.4f} and {hi:.4f} deg")
            ticks.append(int(round(t)))
        return cls(sun_teeth, planet_teeth, ring_teeth, tuple(ticks), fixed)

    @classmethod
    def equally_spaced(cls, sun_teeth: int, planet_teeth: int, ring_teeth: int, n_planets: int,
                       fixed: str = "ring") -> PlanetarySet:
        """``n_planets`` equally spaced planets; needs ``(Z_s + Z_r) / N`` whole."""
        grid = sun_teeth + ring_teeth
        if grid % n_planets:
            raise ValueError(f"{n_planets} equally spaced planets need (Z_s + Z_r)/N whole; "
                             f"{grid}/{n_planets} is not")
        return cls(sun_teeth, planet_teeth, ring_teeth,
                   tuple(i * grid // n_planets for i in range(n_planets)), fixed)

    @property
    def grid(self) -> int:
        """Assembly grid steps per turn, ``Z_s + Z_r``."""
        return self.sun_teeth + self.ring_teeth

    @property
    def n_planets(self) -> int:
        return len(self.planet_ticks)

    @property
    def planet_angles_rad(self) -> np.ndarray:
        """``psi_i`` (rad), against the carrier rotation (contract)."""
        return 2.0 * math.pi * np.asarray(self.planet_ticks, dtype=float) / self.grid

    @property
    def planet_angles_deg(self) -> list[float]:
        return [360.0 * t / self.grid for t in self.planet_ticks]

    def teeth(self, gear: str) -> int:
        return {"sun": self.sun_teeth, "ring": self.ring_teeth, "planet": self.planet_teeth}[gear]

    @property
    def mesh_order(self) -> int:
        """``H_m`` in carrier orders: the held gear's tooth count."""
        return self.teeth(self.fixed)

    @property
    def input_member(self) -> str:
        return "sun" if self.fixed == "ring" else "ring"

    def relative_order(self, member: str) -> Fraction:
        """``rho``: signed turns of ``member`` relative to the carrier per carrier turn (Willis).

        ``(w_s - w_c) Z_s = -(w_r - w_c) Z_r`` and ``(w_p - w_c) Z_p = (w_r - w_c) Z_r``.
        """
        zs, zp, zr = self.sun_teeth, self.planet_teeth, self.ring_teeth
        if self.fixed == "ring":
            table = {"ring": Fraction(-1), "sun": Fraction(zr, zs), "planet": Fraction(-zr, zp)}
        else:
            table = {"sun": Fraction(-1), "ring": Fraction(zs, zr), "planet": Fraction(zs, zp)}
        return table[member]

    def absolute_order(self, member: str) -> Fraction:
        """Turns of ``member`` in the fixed frame per carrier turn (``1 + rho``)."""
        return 1 + self.relative_order(member)

    def mesh_phases_rad(self, gear: str) -> np.ndarray:
        """Phase of planet ``i``'s ``gear`` mesh relative to planet 1: ``sgn(rho_g) Z_g psi_i``."""
        sense = 1 if self.relative_order(gear) > 0 else -1
        return sense * self.teeth(gear) * self.planet_angles_rad

    @property
    def equally_spaced_planets(self) -> bool:
        n = self.n_planets
        return all(t * n == i * self.grid for i, t in enumerate(self.planet_ticks))

    @property
    def in_phase(self) -> bool:
        """Every planet meshes in phase: ``H_m psi_i`` a whole number of turns."""
        return all((self.mesh_order * t) % self.grid == 0 for t in self.planet_ticks)

    @property
    def spacing(self) -> str:
        """``equal`` or ``unequal``, and ``in-phase`` or ``sequential``."""
        return (("equal" if self.equally_spaced_planets else "unequal") + ", "
                + ("in-phase" if self.in_phase else "sequential"))

    def tips_clear(self) -> bool:
        """Neighbouring planets' tip circles (radius ``(Z_p + 2) m / 2``) do not touch."""
        ticks = list(self.planet_ticks) + [self.grid]
        gap = min(b - a for a, b in zip(ticks, ticks[1:], strict=False)) * 2.0 * math.pi / self.grid
        return math.sin(gap / 2.0) > (self.planet_teeth + 2) / (self.sun_teeth + self.planet_teeth)

    def label(self) -> str:
        return f"{self.sun_teeth}/{self.planet_teeth}/{self.ring_teeth} N={self.n_planets}"


def family_separation(gs: PlanetarySet) -> float:
    """Smallest circular distance (orders) between the whole-order grid and the first-order
    sideband fractions of the rotating members (the planet and the input gear), and between
    those members' fractions: what a record must resolve to tell the families apart."""
    points = {"grid": [0.0]}
    for m in ("planet", gs.input_member):
        f = float(gs.relative_order(m)) % 1.0
        points[m] = [f, (1.0 - f) % 1.0]
    best = math.inf
    names = list(points)
    for a_i, a in enumerate(names):
        for b in names[a_i + 1:]:
            for x in points[a]:
                for y in points[b]:
                    d = abs(x - y) % 1.0
                    best = min(best, d, 1.0 - d)
    return best


def random_gearset(rng: np.random.Generator, n_planets: int, fixed: str = "ring",
                   equal: bool = True, min_separation: float = 0.1,
                   teeth_range: tuple[int, int] = (13, 70), mesh_order_range: tuple[int, int] = (40, 170),
                   ) -> PlanetarySet:
    """A random standard set with ``n_planets`` planets on the assembly grid.

    Equal spacing needs ``(Z_s + Z_r) / N`` whole; unequal spacing moves planets 2..N by a few grid
    steps off the equal positions. Every set keeps the planets' tips clear and its families at
    least ``min_separation`` orders apart (:func:`family_separation`).
    """
    lo, hi = teeth_range
    for _ in range(100_000):
        zs = int(rng.integers(lo, hi + 1))
        zp = int(rng.integers(lo, min(hi, 50) + 1))
        zr = zs + 2 * zp
        grid = zs + zr
        h_m = zr if fixed == "ring" else zs
        if not mesh_order_range[0] <= h_m <= mesh_order_range[1] or zs == zp:
            continue
        if equal:
            if grid % n_planets:
                continue
            ticks = tuple(i * grid // n_planets for i in range(n_planets))
        else:
            spread = max(1, grid // (8 * n_planets))
            ticks = [0] + [int(round(i * grid / n_planets)) + int(rng.integers(-spread, spread + 1))
                           for i in range(1, n_planets)]
            if any(b <= a for a, b in zip(ticks, ticks[1:], strict=False)) or ticks[-1] >= grid:
                continue
            ticks = tuple(ticks)
            if all(t * n_planets == i * grid for i, t in enumerate(ticks)):
                continue
        gs = PlanetarySet(zs, zp, zr, ticks, fixed)
        if gs.tips_clear() and family_separation(gs) >= min_separation:
            return gs
    raise RuntimeError(f"no {n_planets}-planet set found; widen teeth_range")


# ------------------------------------------------------------------------------------------------
# machine, fault, acquisition
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Machine:
    """What stays the same between records of one gearbox.

    Parameters
    ----------
    gearset : PlanetarySet
    mesh_amplitudes : tuple of float
        ``A_l`` of mesh harmonics ``l = 1..L`` (m/s^2 at unit path gain).
    ring_mesh_phases_rad, sun_mesh_phases_rad : tuple of float
        Waveform phases ``phi_jl`` per harmonic of each mesh.
    sun_mesh_gain, ring_mesh_gain : float
        Path gains ``S_s``, ``S_r`` of Eq. (17) (the sensor is on the ring).
    sun_ring_phase_rad : float
        ``gamma_sun``, the sun mesh's phase against the ring mesh.
    planet1_offset_deg : float
        Carrier angle from the tachometer pulse to planet 1 entering the sensor's view.
    window_width_factor : float
        Window width over ``2 pi / N`` (1: the paper's Eq. 16).
    """

    gearset: PlanetarySet
    mesh_amplitudes: tuple[float, ...] = (1.0,)
    ring_mesh_phases_rad: tuple[float, ...] = (0.0,)
    sun_mesh_phases_rad: tuple[float, ...] = (0.0,)
    sun_mesh_gain: float = 0.0
    ring_mesh_gain: float = 1.0
    sun_ring_phase_rad: float = 0.0
    planet1_offset_deg: float = 0.0
    window_width_factor: float = 1.0

    def __post_init__(self) -> None:
        n = len(self.mesh_amplitudes)
        if len(self.ring_mesh_phases_rad) != n or len(self.sun_mesh_phases_rad) != n:
            raise ValueError(f"{n} mesh amplitudes: give {n} phases for each mesh")

    def gain(self, gear: str) -> float:
        return self.ring_mesh_gain if gear == "ring" else self.sun_mesh_gain

    def phases(self, gear: str) -> tuple[float, ...]:
        return self.ring_mesh_phases_rad if gear == "ring" else self.sun_mesh_phases_rad

    def offset(self, gear: str) -> float:
        return 0.0 if gear == "ring" else self.sun_ring_phase_rad


@dataclass(frozen=True)
class RunOut:
    """A run-out (eccentricity) of one member.

    Parameters
    ----------
    member : {"sun", "ring", "planet"}
    planet : int, optional
        1-based, planet faults only.
    am_depth : float
        ``m``: relative amplitude modulation of the modulated meshes.
    pm_rad : float
        ``beta``: phase modulation of the mesh (rad at the first mesh harmonic).
    angle_rad : float
        ``epsilon``: the eccentricity's angle at carrier angle 0.
    sharing : {"own", "torque"}
        Planet faults: only its own meshes, or the others take the opposite load change.
    """

    member: str
    planet: int | None = None
    am_depth: float = 0.03
    pm_rad: float = 0.0
    angle_rad: float = 0.0
    sharing: str = "own"

    def __post_init__(self) -> None:
        if self.member not in MEMBERS:
            raise ValueError(f"member = {self.member!r}: use one of {MEMBERS}")
        if (self.member == "planet") != (self.planet is not None):
            raise ValueError("planet: give the 1-based planet for planet faults, and only for them")
        if self.sharing not in ("own", "torque"):
            raise ValueError(f"sharing = {self.sharing!r}: use 'own' or 'torque'")


@dataclass(frozen=True)
class Acquisition:
    """How one record is taken.

    Parameters
    ----------
    carrier_hz : float
        Mean carrier speed (rev/s).
    revolutions : float
        Record length in carrier revolutions.
    sample_rate_hz : float
    speed_drift : float
        Linear speed change over the record relative to the mean: ``f(t) = f_c (1 + d (t/T - 1/2))``.
    start_angle_rad : float
        Carrier angle of the first sample (from a tachometer pulse).
    tachometer : {"carrier", "input", None}
        Shaft of the once-per-revolution pulse train, or no tachometer channel.
    pulses_per_revolution : int
    input_phase_rad : float
        Input-shaft angle at carrier angle 0 (an input tachometer is not locked to the carrier).
    seed : int
        Noise seed.
    """

    carrier_hz: float
    revolutions: float
    sample_rate_hz: float = 20_000.0
    speed_drift: float = 0.0
    start_angle_rad: float = 0.0
    tachometer: str | None = "carrier"
    pulses_per_revolution: int = 1
    input_phase_rad: float = 0.0
    seed: int = 0

    @property
    def n_samples(self) -> int:
        return int(math.floor(self.revolutions / self.carrier_hz * self.sample_rate_hz))

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.sample_rate_hz


@dataclass
class Record:
    """A generated record: the channels, the noise-free signal and the ground truth."""

    time_s: np.ndarray
    acceleration_m_s2: np.ndarray
    tachometer_v: np.ndarray | None
    clean_m_s2: np.ndarray
    carrier_angle_rad: np.ndarray
    truth: dict[str, Any] = field(default_factory=dict)


# ------------------------------------------------------------------------------------------------
# the window and the modulations
# ------------------------------------------------------------------------------------------------
def _window_nu(n_planets: int, width_factor: float) -> float:
    return n_planets / width_factor


def planet_window(x: np.ndarray, n_planets: int, width_factor: float = 1.0) -> np.ndarray:
    """Hann bump of a planet's passage, ``w(x)`` of Eq. (16) as a function of angle (rad).

    ``x`` is the carrier angle since the planet entered the sensor's view; the bump spans
    ``T = 2 pi width_factor / N`` and repeats every turn.
    """
    nu = _window_nu(n_planets, width_factor)
    a = np.mod(np.asarray(x, dtype=float), 2.0 * math.pi)
    return np.where(a < 2.0 * math.pi / nu, 0.5 - 0.5 * np.cos(nu * a), 0.0)


def window_coefficients(n_planets: int, k: np.ndarray, width_factor: float = 1.0) -> np.ndarray:
    """Fourier coefficients ``c_k = (1/2 pi) int w(x) e^{-i k x} dx`` of :func:`planet_window`.

    With ``nu = 2 pi / T``: ``c_k = (1 - e^{-i k T}) nu^2 / (4 pi i k (nu^2 - k^2))``, ``c_0 = 1/(2 nu)``
    and ``c_{+-nu} = -1/(4 nu)`` (``|c_k| = N^2 |sin(pi k/N)| / (2 pi |k| |k^2 - N^2|)`` for
    ``T = 2 pi/N``, McFadden & Smith [2]_).
    """
    nu = _window_nu(n_planets, width_factor)
    t = 2.0 * math.pi / nu
    k = np.asarray(k, dtype=float)
    out = np.empty(k.shape, dtype=complex)
    zero = k == 0
    edge = np.abs(np.abs(k) - nu) < 1e-9
    rest = ~(zero | edge)
    kr = k[rest]
    out[rest] = (1.0 - np.exp(-1j * kr * t)) * nu**2 / (4j * math.pi * kr * (nu**2 - kr**2))
    out[zero] = 1.0 / (2.0 * nu)
    out[edge] = -1.0 / (4.0 * nu)
    return out


def planet_windows(machine: Machine, theta: np.ndarray) -> np.ndarray:
    """``W_i(theta)`` of every planet, shape ``(N, len(theta))``: planet ``i`` enters the sensor's
    view at the carrier angle ``planet1_offset_deg + psi_i`` after a tachometer pulse."""
    gs = machine.gearset
    theta1 = math.radians(machine.planet1_offset_deg)
    theta = np.asarray(theta, dtype=float)
    return np.stack([planet_window(theta - theta1 - psi, gs.n_planets, machine.window_width_factor)
                     for psi in gs.planet_angles_rad])


def _modulation_terms(gs: PlanetarySet, fault: RunOut | None, planet: int, gear: str
                      ) -> tuple[float, float, float]:
    """``(m, beta, delta)`` of planet ``planet``'s (0-based) ``gear`` mesh: the mesh is modulated
    by ``1 + m cos(rho theta + delta)`` and ``beta sin(rho theta + delta)``."""
    if fault is None:
        return 0.0, 0.0, 0.0
    psi = gs.planet_angles_rad
    if fault.member in GEARS:
        if gear != fault.member:
            return 0.0, 0.0, 0.0
        return fault.am_depth, fault.pm_rad, float(psi[planet]) + fault.angle_rad
    delta = fault.angle_rad + (math.pi if gear == "ring" else 0.0)
    if planet == fault.planet - 1:
        return fault.am_depth, fault.pm_rad, delta
    if fault.sharing == "torque":
        return -fault.am_depth / (gs.n_planets - 1), 0.0, delta
    return 0.0, 0.0, delta


def fault_order(gs: PlanetarySet, fault: RunOut | None) -> Fraction:
    """``rho`` of the faulty member (0 for none): the modulation's order against the carrier."""
    return Fraction(0) if fault is None else gs.relative_order(fault.member)


def transducer_signal(machine: Machine, fault: RunOut | None, theta: np.ndarray) -> np.ndarray:
    """Noise-free sensor signal (1) at carrier angles ``theta`` (rad), in m/s^2."""
    gs = machine.gearset
    theta = np.asarray(theta, dtype=float)
    rho = float(fault_order(gs, fault))
    out = np.zeros(theta.shape)
    for i, w in enumerate(planet_windows(machine, theta)):
        inside = w > 0.0
        th = theta[inside]
        acc = np.zeros(th.shape)
        for gear in GEARS:
            gain = machine.gain(gear)
            if gain == 0.0:
                continue
            m, beta, delta = _modulation_terms(gs, fault, i, gear)
            arg = rho * th + delta
            base = gs.mesh_order * th + gs.mesh_phases_rad(gear)[i] + machine.offset(gear)
            pm = beta * np.sin(arg) if beta else 0.0
            mesh = np.zeros(th.shape)
            for ell, (amp, phi) in enumerate(zip(machine.mesh_amplitudes, machine.phases(gear),
                                                 strict=True), start=1):
                mesh += amp * np.cos(ell * (base + pm) + phi)
            acc += gain * (1.0 + m * np.cos(arg)) * mesh if m else gain * mesh
        out[inside] += w[inside] * acc
    return out


# ------------------------------------------------------------------------------------------------
# exact line spectrum
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LineSpectrum:
    """Lines ``a(theta) = sum 2 Re(X e^{i h theta})`` at positive orders ``h = key / denominator``."""

    keys: np.ndarray
    coefficients: np.ndarray
    denominator: int

    @property
    def orders(self) -> np.ndarray:
        return self.keys / self.denominator

    def on_grid(self) -> np.ndarray:
        """Whether each line sits on a whole carrier order."""
        return self.keys % self.denominator == 0

    def evaluate(self, theta: np.ndarray) -> np.ndarray:
        """The signal the lines describe, at carrier angles ``theta`` (rad)."""
        theta = np.asarray(theta, dtype=float)
        out = np.zeros(theta.shape)
        for h, x in zip(self.orders, self.coefficients, strict=True):
            out += 2.0 * (x * np.exp(1j * h * theta)).real
        return out


def line_spectrum(machine: Machine, fault: RunOut | None, denominator: int | None = None,
                  window_harmonics: int = WINDOW_HARMONICS) -> LineSpectrum:
    """Exact lines of (1): orders ``l H_m + k + n rho`` and their complex amplitudes.

    Each planet's mesh term is the product of ``(S_j A_l / 2) e^{i(l (sgn Z_j psi_i + gamma_j) +
    phi_jl)} e^{i l H_m theta}``, the window ``sum_k c_k e^{-i k (theta_1 + psi_i)} e^{i k theta}``
    and the modulation ``sum_n M_n e^{i n delta} e^{i n rho theta}`` with ``M_n = J_n(l beta) +
    (m/2)(J_{n-1}(l beta) + J_{n+1}(l beta))``; its complex conjugate adds the mirrored lines.
    Orders are kept exact as integers over ``denominator`` (that of ``rho``).
    """
    gs = machine.gearset
    rho = fault_order(gs, fault)
    q = rho.denominator if denominator is None else denominator
    if (rho * q).denominator != 1:
        raise ValueError(f"denominator {q} cannot hold the order {rho}")
    p = int(rho * q)
    k = np.arange(-window_harmonics, window_harmonics + 1)
    c = window_coefficients(gs.n_planets, k, machine.window_width_factor)
    theta1 = math.radians(machine.planet1_offset_deg)
    all_keys, all_vals = [], []
    for i, psi in enumerate(gs.planet_angles_rad):
        win = c * np.exp(-1j * k * (theta1 + psi))
        for gear in GEARS:
            gain = machine.gain(gear)
            if gain == 0.0:
                continue
            m, beta, delta = _modulation_terms(gs, fault, i, gear)
            mesh_phase = gs.mesh_phases_rad(gear)[i] + machine.offset(gear)
            for ell, (amp, phi) in enumerate(zip(machine.mesh_amplitudes, machine.phases(gear),
                                                 strict=True), start=1):
                n_max = 0 if (m == 0 and beta == 0) else (1 if beta == 0 else 8)
                n = np.arange(-n_max, n_max + 1)
                mod = jv(n, ell * beta) + 0.5 * m * (jv(n - 1, ell * beta) + jv(n + 1, ell * beta))
                mod = mod * np.exp(1j * n * delta)
                base = 0.5 * gain * amp * np.exp(1j * (ell * mesh_phase + phi))
                vals = base * np.outer(win, mod)
                keys = (ell * gs.mesh_order + k)[:, None] * q + n[None, :] * p
                all_keys.append(keys.ravel())
                all_vals.append(vals.ravel())
    if not all_keys:
        return LineSpectrum(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=complex), q)
    keys = np.concatenate(all_keys).astype(np.int64)
    vals = np.concatenate(all_vals)
    # The real signal's positive-order line X(h) = P(h) + conj(P(-h)), P the terms above.
    keys = np.concatenate([keys, -keys])
    vals = np.concatenate([vals, np.conj(vals)])
    pos = keys > 0
    uniq, inv = np.unique(keys[pos], return_inverse=True)
    total = np.zeros(uniq.size, dtype=complex)
    np.add.at(total, inv, vals[pos])
    return LineSpectrum(uniq, total, q)


def fault_lines(machine: Machine, fault: RunOut) -> LineSpectrum:
    """The lines by which the faulty machine differs from the same machine healthy.

    For a rotating member only the lines off the whole-order grid (what a record alone can show);
    for the held member every changed line (a baseline is needed to see them).
    """
    faulty = line_spectrum(machine, fault)
    q = faulty.denominator
    healthy = line_spectrum(machine, None, denominator=q)
    keys = np.union1d(faulty.keys, healthy.keys)
    diff = np.zeros(keys.size, dtype=complex)
    diff[np.searchsorted(keys, faulty.keys)] += faulty.coefficients
    diff[np.searchsorted(keys, healthy.keys)] -= healthy.coefficients
    held = fault.member == machine.gearset.fixed
    keep = np.abs(diff) > 1e-12 * max(1e-300, float(np.abs(healthy.coefficients).max(initial=0.0)))
    if not held:
        keep &= keys % q != 0
    return LineSpectrum(keys[keep], diff[keep], q)


def per_bin_noise(noise_rms: float, n_samples: int) -> float:
    """Variance of a noise-only complex line amplitude: ``sigma^2 / M``."""
    return noise_rms**2 / n_samples


def ideal_detector(machine: Machine, fault: RunOut | None, bin_noise: float) -> dict[str, Any]:
    """What a detector knowing the fault's exact lines could see, in dB over the per-bin noise.

    Parameters
    ----------
    machine, fault
    bin_noise : float
        Variance of a noise-only complex line amplitude (:func:`per_bin_noise`; for a held-member
        fault the record's and the baseline's summed).

    Returns
    -------
    dict
        ``strongest_line_db``, ``strongest_order``, ``family_power_db`` (the summed power of every
        fault line), ``first_order_power_db`` (lines ``l H_m + k +- rho`` of the first mesh
        harmonic only), ``lines``; ``None`` values for a healthy record.
    """
    if fault is None:
        return {"strongest_line_db": None, "strongest_order": None, "family_power_db": None,
                "first_order_power_db": None, "lines": 0}
    lines = fault_lines(machine, fault)
    if lines.keys.size == 0:
        return {"strongest_line_db": -math.inf, "strongest_order": None,
                "family_power_db": -math.inf, "first_order_power_db": -math.inf, "lines": 0}
    power = np.abs(lines.coefficients) ** 2
    top = int(np.argmax(power))
    gs = machine.gearset
    rho = float(fault_order(gs, fault))
    h = lines.orders
    near = np.abs(h - gs.mesh_order) < gs.mesh_order / 2.0
    first = near & ((np.abs(np.mod(h - rho + 0.5, 1.0) - 0.5) < 1e-9)
                    | (np.abs(np.mod(h + rho + 0.5, 1.0) - 0.5) < 1e-9))

    def db(x: float) -> float:
        return 10.0 * math.log10(x / bin_noise) if x > 0 else -math.inf

    return {"strongest_line_db": db(float(power[top])), "strongest_order": float(h[top]),
            "family_power_db": db(float(power.sum())),
            "first_order_power_db": db(float(power[first].sum())), "lines": int(h.size)}


# ------------------------------------------------------------------------------------------------
# time domain: speed, tachometer, noise
# ------------------------------------------------------------------------------------------------
def carrier_angle(time_s: np.ndarray, acq: Acquisition) -> np.ndarray:
    """Carrier angle (rad) at ``time_s`` for a linear speed drift about the mean speed.

    ``f(t) = f_c (1 + d (t/T - 1/2))`` integrates to ``theta(t) = theta_0 + 2 pi f_c (t + d (t^2/(2T)
    - t/2))``: the record still holds ``f_c T`` turns.
    """
    t = np.asarray(time_s, dtype=float)
    span = acq.n_samples / acq.sample_rate_hz
    d = acq.speed_drift
    return acq.start_angle_rad + 2.0 * math.pi * acq.carrier_hz * (t + d * (t**2 / (2.0 * span) - t / 2.0))


def carrier_speed_hz(time_s: np.ndarray, acq: Acquisition) -> np.ndarray:
    span = acq.n_samples / acq.sample_rate_hz
    return acq.carrier_hz * (1.0 + acq.speed_drift * (np.asarray(time_s) / span - 0.5))


def _logistic(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * np.clip(x, -60.0, 60.0)))


def pulse_train(shaft_rev: np.ndarray, shaft_hz: np.ndarray, sample_rate_hz: float,
                pulses_per_revolution: int = 1, duty: float = TACHO_DUTY,
                high_v: float = TACHO_HIGH_V) -> np.ndarray:
    """Tachometer voltage: a rising edge at every ``1/ppr`` of a shaft turn (mid-level crossing
    exactly there), high for ``duty`` of a pulse period, logistic edges of a few samples."""
    u = np.asarray(shaft_rev, dtype=float) * pulses_per_revolution
    rate = np.asarray(shaft_hz, dtype=float) * pulses_per_revolution
    # Pulse periods since the middle of the nearest pulse, in [-1/2, 1/2): both edges inside.
    centred = np.mod(u - duty / 2.0 + 0.5, 1.0) - 0.5
    dt = centred / rate
    half = duty / 2.0 / rate
    scale = TACHO_EDGE_SAMPLES / sample_rate_hz
    return high_v * (_logistic((dt + half) / scale) - _logistic((dt - half) / scale))


def generate(machine: Machine, fault: RunOut | None, acq: Acquisition, snr_db: float | None = None,
             noise_rms: float | None = None, with_baseline: bool = False,
             baseline_noise_rms: float | None = None) -> Record:
    """One record: acceleration, tachometer, noise-free signal and ground truth.

    Parameters
    ----------
    machine, fault, acq
    snr_db : float, optional
        Broadband SNR (dB): ``sigma = rms(clean) / 10^(snr/20)``. Give this or ``noise_rms``.
    noise_rms : float, optional
        ``sigma`` directly (m/s^2).
    with_baseline : bool
        The record will be judged against a healthy baseline (held-member faults): the
        baseline's per-bin noise joins the record's in the ideal detector's figures.
    baseline_noise_rms : float, optional
        That baseline's noise (default: the record's).
    """
    gs = machine.gearset
    fs = acq.sample_rate_hz
    n = acq.n_samples
    t = np.arange(n) / fs
    theta = carrier_angle(t, acq)
    clean = transducer_signal(machine, fault, theta)
    rms = float(np.std(clean))
    if noise_rms is None:
        if snr_db is None:
            raise ValueError("give snr_db or noise_rms")
        noise_rms = rms / 10.0 ** (snr_db / 20.0)
    rng = np.random.default_rng(acq.seed)
    acc = clean + rng.normal(0.0, noise_rms, n) if noise_rms > 0 else clean.copy()
    tach = None
    speed = carrier_speed_hz(t, acq)
    if acq.tachometer == "carrier":
        tach = pulse_train(theta / (2.0 * math.pi), speed, fs, acq.pulses_per_revolution)
    elif acq.tachometer == "input":
        ratio = float(gs.absolute_order(gs.input_member))
        shaft = (ratio * theta + acq.input_phase_rad) / (2.0 * math.pi)
        tach = pulse_train(shaft, ratio * speed, fs, acq.pulses_per_revolution)
    elif acq.tachometer is not None:
        raise ValueError(f"tachometer = {acq.tachometer!r}: use 'carrier', 'input' or None")
    if tach is not None:
        tach = tach + rng.normal(0.0, TACHO_NOISE_V, n)
    whole = math.floor(float((theta[-1] - theta[0]) / (2.0 * math.pi)) + 1e-9)
    m_used = int(round(whole / acq.carrier_hz * fs))
    bin_noise = per_bin_noise(noise_rms, m_used)
    held = fault is not None and fault.member == gs.fixed
    if held and with_baseline:
        bin_noise += per_bin_noise(noise_rms if baseline_noise_rms is None else baseline_noise_rms,
                                   m_used)
    healthy_lines = line_spectrum(machine, None)
    mesh_line = np.abs(healthy_lines.coefficients).max() ** 2
    truth = {
        "gearset": {"sun_teeth": gs.sun_teeth, "planet_teeth": gs.planet_teeth,
                    "ring_teeth": gs.ring_teeth, "planet_angles_deg": gs.planet_angles_deg,
                    "planet_ticks": list(gs.planet_ticks), "fixed": gs.fixed,
                    "n_planets": gs.n_planets, "spacing": gs.spacing, "label": gs.label()},
        "orders": {"mesh": gs.mesh_order,
                   **{f"{m}_relative": float(gs.relative_order(m)) for m in MEMBERS},
                   **{f"{m}_absolute": float(gs.absolute_order(m)) for m in MEMBERS}},
        "fault": None if fault is None else asdict(fault),
        "held_fault": held,
        "machine": {"mesh_amplitudes": list(machine.mesh_amplitudes),
                    "sun_mesh_gain": machine.sun_mesh_gain, "ring_mesh_gain": machine.ring_mesh_gain,
                    "sun_ring_phase_rad": machine.sun_ring_phase_rad,
                    "window_width_factor": machine.window_width_factor},
        "planet1_offset_deg": machine.planet1_offset_deg,
        "acquisition": asdict(acq),
        "mesh_frequency_hz": gs.mesh_order * acq.carrier_hz,
        "snr_db": 20.0 * math.log10(rms / noise_rms) if noise_rms > 0 else math.inf,
        "noise_rms_m_s2": noise_rms,
        "signal_rms_m_s2": rms,
        "samples_in_whole_revolutions": m_used,
        "mesh_line_bin_snr_db": 10.0 * math.log10(mesh_line / bin_noise) if bin_noise > 0 else math.inf,
        "ideal": ideal_detector(machine, fault, bin_noise) if bin_noise > 0 else None,
    }
    return Record(t, acc, tach, clean, theta, truth)


# ------------------------------------------------------------------------------------------------
# files
# ------------------------------------------------------------------------------------------------
def write_csv(path: str | Path, record: Record) -> None:
    """The project's CSV recording (contract): header, then ``time_s`` with 12 decimals, the
    acceleration with 9 significant digits and the tachometer (when there is one)."""
    cols = [record.time_s, record.acceleration_m_s2]
    fmt = ["%.12f", "%.9g"]
    header = "time_s,acceleration_m_s2"
    if record.tachometer_v is not None:
        cols.append(record.tachometer_v)
        fmt.append("%.6g")
        header = CSV_HEADER
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w", encoding="ascii", newline="\n") as fh:
        np.savetxt(fh, np.column_stack(cols), fmt=",".join(fmt), header=header, comments="")
    tmp.replace(path)


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v)) if isinstance(v, float) else str(v)


def gearset_tables(machine: Machine, acq: Acquisition, declared_mesh_hz: float | None = None,
                   tachometer_keys: bool = True) -> dict[str, dict[str, Any]]:
    """The facts a user would declare: ``[gearset]``, ``[operating]``, ``[sensor]``.

    ``declared_mesh_hz`` defaults to the record's mean mesh frequency. With ``tachometer_keys`` the
    tachometer's shaft and pulses per revolution are declared too (``tachometer_shaft`` =
    ``"carrier"`` | ``"input"``, ``tachometer_pulses_per_revolution``; the diagnosis reads them,
    ``docs/cli.md``).
    """
    gs = machine.gearset
    sensor: dict[str, Any] = {"sample_rate_hz": acq.sample_rate_hz}
    if acq.tachometer == "carrier":
        sensor["planet1_offset_deg"] = machine.planet1_offset_deg
    if tachometer_keys and acq.tachometer is not None:
        sensor["tachometer_shaft"] = acq.tachometer
        sensor["tachometer_pulses_per_revolution"] = acq.pulses_per_revolution
    return {
        "gearset": {"sun_teeth": gs.sun_teeth, "planet_teeth": gs.planet_teeth,
                    "ring_teeth": gs.ring_teeth, "planet_angles_deg": gs.planet_angles_deg,
                    "fixed": gs.fixed},
        "operating": {"mesh_frequency_hz": declared_mesh_hz if declared_mesh_hz is not None
                      else gs.mesh_order * acq.carrier_hz},
        "sensor": sensor,
    }


def write_toml(path: str | Path, tables: dict[str, dict[str, Any]]) -> None:
    """A TOML file of flat tables (numbers, strings, booleans, lists)."""
    lines = []
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items())
        lines.append("")
    Path(path).write_text("\n".join(lines), encoding="utf-8")


# ------------------------------------------------------------------------------------------------
# command line: one record, for reproducers
# ------------------------------------------------------------------------------------------------
def _parse_fault(text: str, angle_rad: float, am: float, pm: float) -> RunOut | None:
    """``healthy``, ``sun``, ``ring``, ``planet:P`` or ``planet:P:torque``."""
    if text == "healthy":
        return None
    parts = text.split(":")
    if parts[0] == "planet":
        sharing = parts[2] if len(parts) > 2 else "own"
        return RunOut("planet", int(parts[1]), am, pm, angle_rad, sharing)
    return RunOut(parts[0], None, am, pm, angle_rad)


def main(argv: list[str] | None = None) -> int:
    """Write one record (``record.csv``, ``gearset.toml``, ``truth.json``, optionally
    ``baseline.csv``) into a directory; prints the ideal detector's figures."""
    import argparse
    import json

    p = argparse.ArgumentParser(description="one record of the independent generator")
    p.add_argument("-o", "--out", required=True, help="directory to write into")
    p.add_argument("--teeth", default="80/30/140", help="Z_s/Z_p/Z_r")
    p.add_argument("--planets", type=int, default=4, help="equally spaced planets")
    p.add_argument("--ticks", help="planet positions in assembly-grid steps, e.g. 0,50,99,149")
    p.add_argument("--fixed", default="ring", choices=GEARS)
    p.add_argument("--fault", default="healthy", help="healthy | sun | ring | planet:P[:torque]")
    p.add_argument("--am", type=float, default=0.03)
    p.add_argument("--pm", type=float, default=0.0)
    p.add_argument("--fault-angle-deg", type=float, default=0.0)
    p.add_argument("--harmonics", type=int, default=1)
    p.add_argument("--sun-gain", type=float, default=0.4)
    p.add_argument("--offset-deg", type=float, default=0.0, help="planet1_offset_deg")
    p.add_argument("--mesh-hz", type=float, default=400.0)
    p.add_argument("--revs", type=float, default=30.0)
    p.add_argument("--drift", type=float, default=0.0)
    p.add_argument("--start-deg", type=float, default=0.0)
    p.add_argument("--snr-db", type=float, default=20.0)
    p.add_argument("--tach", default="carrier", choices=["carrier", "input", "none"])
    p.add_argument("--ppr", type=int, default=1)
    p.add_argument("--baseline", action="store_true", help="also write a healthy baseline.csv")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    zs, zp, zr = (int(x) for x in args.teeth.split("/"))
    if args.ticks:
        gs = PlanetarySet(zs, zp, zr, tuple(int(x) for x in args.ticks.split(",")), args.fixed)
    else:
        gs = PlanetarySet.equally_spaced(zs, zp, zr, args.planets, args.fixed)
    h = args.harmonics
    machine = Machine(gs, tuple(1.0 / ell for ell in range(1, h + 1)), (0.3,) * h, (1.1,) * h,
                      sun_mesh_gain=args.sun_gain, sun_ring_phase_rad=0.7,
                      planet1_offset_deg=args.offset_deg)
    fault = _parse_fault(args.fault, math.radians(args.fault_angle_deg), args.am, args.pm)
    acq = Acquisition(carrier_hz=args.mesh_hz / gs.mesh_order, revolutions=args.revs,
                      speed_drift=args.drift, start_angle_rad=math.radians(args.start_deg),
                      tachometer=None if args.tach == "none" else args.tach,
                      pulses_per_revolution=args.ppr, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rec = generate(machine, fault, acq, snr_db=args.snr_db, with_baseline=args.baseline)
    write_csv(out / "record.csv", rec)
    write_toml(out / "gearset.toml", gearset_tables(machine, acq))
    if args.baseline:
        base = generate(machine, None, Acquisition(**{**asdict(acq), "seed": args.seed + 1000,
                                                      "start_angle_rad": acq.start_angle_rad + 1.0}),
                        noise_rms=rec.truth["noise_rms_m_s2"])
        write_csv(out / "baseline.csv", base)
    (out / "truth.json").write_text(json.dumps(rec.truth, indent=1, default=str))
    print(json.dumps({"ideal": rec.truth["ideal"], "snr_db": rec.truth["snr_db"],
                      "set": gs.label(), "spacing": gs.spacing}, default=str))
    return 0


if __name__ == "__main__":
    import sys

    sys.exit(main())
