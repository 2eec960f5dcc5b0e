"""Fixed-step time integration of Eq. (6a) in a compiled (numba) kernel.

Scheme. Classical fourth-order Runge-Kutta on ``(Q, dQ/dt)`` with a fixed step. The excitations
(Eqs. 9-15) do not depend on the state, so they are evaluated a chunk at a time, on the half-step
grid the scheme needs, by the compiled :meth:`~simulator.excitation.MeshExcitation.evaluate_rows`
(time-major arrays the kernel reads row by row); the kernel does only the state-dependent work:
the linear bearing forces, the mesh deflections ``p = g.Q + d`` of Eq. (1b), the contact switch
``h = 0`` when ``p < 0`` (Eq. 2) and the mesh forces of Eq. (1a).

Step rule (:func:`choose_step`). RK4 is stable for ``|lambda| dt < 2.78`` along the imaginary and
negative real axes; the step is ``dt = 2 / omega_max`` (70 % of that bound, ``omega_max`` the
highest undamped natural frequency), lowered to ``dt = 1/(m f_s)`` with ``m`` the smallest whole
number that makes the integrator rate a multiple of the output rate ``f_s``.

Output rate. Mesh forces and displacements are low-pass filtered (linear-phase Kaiser FIR, stop
band 80 dB from 0.6 ``f_s``, pass band to 0.4 ``f_s``) and taken every ``m``-th step, so nothing
above the new Nyquist frequency aliases into the record. The filter is centred, so output sample
``k`` is the response at exactly ``t = k / f_s``.

Start-up (:func:`transient_duration`). Integration starts from the static equilibrium under the
mean mesh stiffness (``K Q0 = F-bar``, rigid-body component zero) at rest, ``T_drop`` before the
kept record: ``T_drop = ln(10^4) / sigma_min``, the time in which the slowest-decaying elastic mode
(decay rate ``sigma_min = min(-Re lambda)`` of the damped mean system) falls to 1e-4 of its start.
The load is orthogonal to the rigid-body rotation and so are all mesh forces, so that mode is never
driven; what round-off puts into it (about 1e-13 of the elastic displacement per second) is
projected out after every chunk of steps, so it does not drift.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
import scipy.linalg
import scipy.signal
import scipy.sparse

from simulator.excitation import MeshExcitation
from simulator.model import LinearModel

RK4_STABILITY_FRACTION = 2.0
TRANSIENT_DECAY = 1e-4
AA_PASSBAND, AA_STOPBAND, AA_ATTENUATION_DB = 0.4, 0.6, 80.0
CHUNK_STEPS = 16384


@numba.njit(cache=True, inline="always")
def _accelerations(q, v, k_mesh, d, d_dot, minv, lin_ptr, lin_col, lin_val, load, g_idx, g_val,
                   c_mesh, separation, acc, force):
    # Bearing and pin forces: rows of the sparse [K_b | C_b] applied to (q, v).
    nd = q.size
    for a in range(nd):
        s = load[a]
        for j in range(lin_ptr[a], lin_ptr[a + 1]):
            c = lin_col[j]
            s -= lin_val[j] * (q[c] if c < nd else v[c - nd])
        acc[a] = s
    n_mesh = g_idx.shape[0]
    for m in range(n_mesh):
        p = d[m]
        p_dot = d_dot[m]
        for j in range(g_idx.shape[1]):
            p += g_val[m, j] * q[g_idx[m, j]]
            p_dot += g_val[m, j] * v[g_idx[m, j]]
        f = c_mesh[m] * p_dot + k_mesh[m] * p
        if separation and p < 0.0:
            f = 0.0
        force[m] = f
        for j in range(g_idx.shape[1]):
            acc[g_idx[m, j]] -= f * g_val[m, j]
    for a in range(nd):
        acc[a] *= minv[a]


@numba.njit(cache=True)
def rk4_chunk(q, v, dt, k_half, d_half, dd_half, minv, lin_ptr, lin_col, lin_val, load, g_idx,
              g_val, c_mesh, separation, forces_out, q_out, store_q):
    """Advance ``q, v`` (in place) by ``forces_out.shape[0]`` RK4 steps.

    ``k_half``, ``d_half``, ``dd_half`` hold the excitation on the half-step grid, one row per
    half step (2 S + 1 rows, one column per mesh).
    Row ``n`` of ``forces_out`` (and of ``q_out`` when ``store_q``) is the state at the start of
    step ``n``.
    """
    nd = q.size
    n_mesh = g_idx.shape[0]
    a1 = np.empty(nd)
    a2 = np.empty(nd)
    a3 = np.empty(nd)
    a4 = np.empty(nd)
    q2 = np.empty(nd)
    v2 = np.empty(nd)
    q3 = np.empty(nd)
    v3 = np.empty(nd)
    q4 = np.empty(nd)
    v4 = np.empty(nd)
    f = np.empty(n_mesh)
    f_scratch = np.empty(n_mesh)
    half = 0.5 * dt
    for n in range(forces_out.shape[0]):
        c0, c1, c2 = 2 * n, 2 * n + 1, 2 * n + 2
        _accelerations(q, v, k_half[c0], d_half[c0], dd_half[c0], minv, lin_ptr, lin_col,
                       lin_val, load, g_idx, g_val, c_mesh, separation, a1, f)
        for m in range(n_mesh):
            forces_out[n, m] = f[m]
        if store_q:
            for a in range(nd):
                q_out[n, a] = q[a]
        for a in range(nd):
            q2[a] = q[a] + half * v[a]
            v2[a] = v[a] + half * a1[a]
        _accelerations(q2, v2, k_half[c1], d_half[c1], dd_half[c1], minv, lin_ptr, lin_col,
                       lin_val, load, g_idx, g_val, c_mesh, separation, a2, f_scratch)
        for a in range(nd):
            q3[a] = q[a] + half * v2[a]
            v3[a] = v[a] + half * a2[a]
        _accelerations(q3, v3, k_half[c1], d_half[c1], dd_half[c1], minv, lin_ptr, lin_col,
                       lin_val, load, g_idx, g_val, c_mesh, separation, a3, f_scratch)
        for a in range(nd):
            q4[a] = q[a] + dt * v3[a]
            v4[a] = v[a] + dt * a3[a]
        _accelerations(q4, v4, k_half[c2], d_half[c2], dd_half[c2], minv, lin_ptr, lin_col,
                       lin_val, load, g_idx, g_val, c_mesh, separation, a4, f_scratch)
        sixth = dt / 6.0
        for a in range(nd):
            q[a] += sixth * (v[a] + 2.0 * v2[a] + 2.0 * v3[a] + v4[a])
            v[a] += sixth * (a1[a] + 2.0 * a2[a] + 2.0 * a3[a] + a4[a])


def choose_step(highest_natural_frequency_hz: float, sample_rate_hz: float) -> tuple[float, int]:
    """Integrator step (s) and the whole oversampling factor ``m`` over the output rate.

    ``dt = 1 / (m f_s)`` with the smallest ``m >= 2`` such that ``dt <= 2 / omega_max``.
    """
    dt_max = RK4_STABILITY_FRACTION / (2.0 * math.pi * highest_natural_frequency_hz)
    m = max(2, math.ceil(1.0 / (sample_rate_hz * dt_max) - 1e-9))
    return 1.0 / (m * sample_rate_hz), m


def state_matrix(model: LinearModel) -> np.ndarray:
    """First-order matrix of the damped mean-stiffness system, ``x = (Q, dQ/dt)``."""
    nd = model.mass.size
    minv = 1.0 / model.mass
    a = np.zeros((2 * nd, 2 * nd))
    a[:nd, nd:] = np.eye(nd)
    a[nd:, :nd] = -minv[:, None] * model.stiffness()
    a[nd:, nd:] = -minv[:, None] * model.damping()
    return a


def slowest_decay_rate(model: LinearModel) -> float:
    """``sigma_min``: the smallest decay rate (1/s) of the elastic (non-rigid) damped modes."""
    lam = scipy.linalg.eigvals(state_matrix(model))
    scale = np.abs(lam).max()
    elastic = lam[np.abs(lam) > 1e-7 * scale]
    return float(np.min(-elastic.real))


def transient_duration(model: LinearModel) -> float:
    """Start-up time to drop (s): ``ln(1/1e-4) / sigma_min``."""
    sigma = slowest_decay_rate(model)
    if sigma <= 0.0:
        raise ValueError("an undamped elastic mode never settles: give damping > 0")
    return math.log(1.0 / TRANSIENT_DECAY) / sigma


def static_equilibrium(model: LinearModel, load: np.ndarray) -> np.ndarray:
    """``Q0`` with ``K Q0 = F-bar`` and no rigid-body component (mass-orthogonal)."""
    k = model.stiffness()
    rigid = model.rigid_body_modes()
    if rigid.shape[1] == 0:
        return np.linalg.solve(k, load)
    # Augment with the mass-orthogonality constraints: a square, regular system.
    mr = model.mass[:, None] * rigid
    nr = rigid.shape[1]
    aug = np.block([[k, mr], [mr.T, np.zeros((nr, nr))]])
    sol = np.linalg.solve(aug, np.r_[load, np.zeros(nr)])
    return sol[: load.size]


def anti_alias_filter(factor: int) -> np.ndarray:
    """Linear-phase FIR for decimation by ``factor`` (odd length, unit DC gain)."""
    nyquist_in = 0.5 * factor  # in units of the output rate
    width = (AA_STOPBAND - AA_PASSBAND) / nyquist_in
    numtaps, beta = scipy.signal.kaiserord(AA_ATTENUATION_DB, width)
    numtaps |= 1
    cutoff = 0.5 * (AA_PASSBAND + AA_STOPBAND) / nyquist_in
    return scipy.signal.firwin(numtaps, cutoff, window=("kaiser", beta))


@dataclass(frozen=True)
class DynamicResponse:
    """Output of :func:`integrate` at the requested sample rate.

    Attributes
    ----------
    sample_rate_hz : float
    mesh_force_sp_n, mesh_force_rp_n : ndarray, shape (N, T)
        ``F_spi(t)``, ``F_rpi(t)`` of Eq. (1a) (N).
    displacement_m : ndarray, shape (3(N+3), T) or None
        ``Q(t)`` (m; rotations as ``u = r theta``), every coordinate of Eq. (6b); a rotation held
        by the kinematic constraint is zero.
    step_s : float
        Integrator step.
    transient_s : float
        Start-up time integrated and dropped.
    contact_loss_fraction : ndarray, shape (2N,)
        Fraction of integrator steps after the start-up transient that each mesh spent
        separated (``h = 0``).
    """

    sample_rate_hz: float
    mesh_force_sp_n: np.ndarray
    mesh_force_rp_n: np.ndarray
    displacement_m: np.ndarray | None
    step_s: float
    transient_s: float
    contact_loss_fraction: np.ndarray

    @property
    def n_samples(self) -> int:
        return self.mesh_force_sp_n.shape[1]

    @property
    def time_s(self) -> np.ndarray:
        return np.arange(self.n_samples) / self.sample_rate_hz

    @property
    def tooth_separation(self) -> bool:
        return bool(np.any(self.contact_loss_fraction > 0.0))


def _sparse_rows(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    nz = max(int((row != 0).sum()) for row in g)
    idx = np.zeros((g.shape[0], nz), dtype=np.int64)
    val = np.zeros((g.shape[0], nz))
    for m, row in enumerate(g):
        cols = np.flatnonzero(row)
        idx[m, : cols.size] = cols
        val[m, : cols.size] = row[cols]
    return idx, val


def integrate(model: LinearModel, excitation: MeshExcitation, sun_torque_nm: float,
              sample_rate_hz: float, duration_s: float, *, highest_frequency_hz: float,
              tooth_separation: bool = True, step_s: float | None = None,
              transient_s: float | None = None, displacements: bool = False,
              progress: Callable[[float], None] | None = None) -> DynamicResponse:
    """Integrate Eq. (6a) and return mesh forces (and optionally displacements) at ``f_s``.

    Parameters
    ----------
    model : LinearModel
        Constant matrices, mesh geometry and the unit-torque load pattern.
    excitation : MeshExcitation
    sun_torque_nm : float
        Scales the load pattern (Eq. 8a).
    sample_rate_hz, duration_s : float
        Output rate and length of the kept record (after the start-up transient).
    highest_frequency_hz : float
        Highest natural frequency, for the step rule.
    tooth_separation : bool
        Apply the contact switch ``h`` of Eq. (2).
    step_s, transient_s : float, optional
        Overrides of the step rule and of the start-up criterion.
    displacements : bool
        Also return ``Q(t)``.
    progress : callable, optional
        Called with the completed fraction (0..1) after each chunk.

    Returns
    -------
    DynamicResponse
    """
    if step_s is None:
        dt, factor = choose_step(highest_frequency_hz, sample_rate_hz)
    else:
        factor = max(1, round(1.0 / (step_s * sample_rate_hz)))
        dt = 1.0 / (factor * sample_rate_hz)
    h = anti_alias_filter(factor) if factor > 1 else np.ones(1)
    delay = (h.size - 1) // 2
    t_drop = transient_duration(model) if transient_s is None else transient_s
    n_drop = max(math.ceil(t_drop / dt), delay)
    n_keep = int(round(duration_s * sample_rate_hz))
    if n_keep < 2:
        raise ValueError("duration_s * sample_rate_hz gives fewer than 2 samples")
    n_total = n_drop + (n_keep - 1) * factor + delay + 1
    t_start = -n_drop * dt

    load = model.static_load * sun_torque_nm
    rigid = model.rigid_body_modes()
    rigid_m = rigid.T * model.mass  # R^T M, with R^T M R = I
    q = static_equilibrium(model, load).copy()
    v = np.zeros_like(q)
    minv = 1.0 / model.mass
    lin = scipy.sparse.csr_matrix(np.hstack([model.bearing_stiffness, model.bearing_damping]))
    lin.indices = lin.indices.astype(np.int64)
    lin.indptr = lin.indptr.astype(np.int64)
    g_idx, g_val = _sparse_rows(model.mesh_vectors)
    n_mesh = g_idx.shape[0]
    nd = q.size
    channels = n_mesh + (nd if displacements else 0)
    out = np.empty((channels, n_keep))
    contact_lost = np.zeros(n_mesh, dtype=np.int64)
    counted = 0
    history = np.zeros((0, channels))  # internal samples not yet consumed by the filter
    history_start = 0  # internal index of history[0]
    next_k = 0
    done = 0
    while done < n_total:
        steps = min(CHUNK_STEPS, n_total - done)
        t = t_start + (done + 0.5 * np.arange(2 * steps + 1)) * dt
        k_half, d_half, dd_half = excitation.evaluate_rows(t)
        forces = np.empty((steps, n_mesh))
        q_out = np.empty((steps, nd)) if displacements else np.empty((1, nd))
        rk4_chunk(q, v, dt, k_half, d_half, dd_half, minv, lin.indptr, lin.indices, lin.data,
                  load, g_idx, g_val, model.mesh_damping, tooth_separation, forces, q_out,
                  displacements)
        first_kept = min(max(0, n_drop - done), steps)
        if tooth_separation:
            # Only the kept record counts: a start-up transient may open a mesh once.
            contact_lost += np.count_nonzero(forces[first_kept:] == 0.0, axis=0)
        counted += steps - first_kept
        q -= rigid @ (rigid_m @ q)
        v -= rigid @ (rigid_m @ v)
        block = np.hstack([forces, q_out]) if displacements else forces
        history = np.vstack([history, block])
        done += steps
        # Output k needs internal samples n_k - delay .. n_k + delay, n_k = n_drop + k factor.
        last_ready = (history_start + history.shape[0] - 1 - delay - n_drop) // factor
        last_ready = min(last_ready, n_keep - 1)
        if last_ready >= next_k:
            # Windows starting at n_k - delay, every factor-th: a strided view, no copy.
            first = n_drop + next_k * factor - history_start - delay
            last = n_drop + last_ready * factor - history_start - delay
            windows = np.lib.stride_tricks.sliding_window_view(history, h.size, axis=0)
            out[:, next_k:last_ready + 1] = np.einsum("kcj,j->ck",
                                                      windows[first:last + 1:factor], h[::-1])
            next_k = last_ready + 1
        # Drop what no later output needs; never more than is held (while the start-up transient
        # spans several chunks, the first needed sample lies beyond the history).
        keep_from = min(max(0, n_drop + next_k * factor - delay - history_start),
                        history.shape[0])
        history = history[keep_from:]
        history_start += keep_from
        if progress is not None:
            progress(done / n_total)
    n = model.n_planets
    return DynamicResponse(
        sample_rate_hz=sample_rate_hz,
        mesh_force_sp_n=out[:n],
        mesh_force_rp_n=out[n:n_mesh],
        displacement_m=model.full(out[n_mesh:]) if displacements else None,
        step_s=dt,
        transient_s=n_drop * dt,
        contact_loss_fraction=contact_lost / max(counted, 1),
    )
