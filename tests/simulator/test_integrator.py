"""Time integration against exact results: FRF, step convergence, load sharing, separation, drift."""

from __future__ import annotations

import numpy as np
import pytest

from simulator.dynamics import simulate_dynamics
from simulator.faults import build_excitation
from simulator.integrator import CHUNK_STEPS, choose_step, static_equilibrium, transient_duration
from simulator.model import build_linear_model
from simulator.parameters import resolve_physics
from tests.simulator.conftest import scenario_with

NO_FAULTS: list = []


def linear_case(**physics: object):
    """Constant mesh stiffness, harmonic transmission error, no faults, contact switch off."""
    return scenario_with(
        physics={"mesh_stiffness_variation_sp_n_per_m": 0.0,
                 "mesh_stiffness_variation_rp_n_per_m": 0.0, **physics},
        model={"tooth_separation": False, "convention": "physical", "fm_form": "phase"},
        sensor={"duration_s": 0.25}, faults=NO_FAULTS)


def steady_state_mesh_forces(scenario) -> tuple[np.ndarray, np.ndarray]:
    """Exact frequency-response solution of Eq. (6a) with k(t) = k-bar and e = e0 sin(wt + phi).

    ``(-w^2 M + i w C + K) Q = -sum_m g_m (k_m + i w c_m) D_m`` with ``d_m = Im(D_m e^{iwt})``;
    the mesh force is ``F_m = k_m g.q0 + Im((k_m + i w c_m)(g.Q + D_m) e^{iwt})``.
    """
    params = resolve_physics(scenario.gearset, scenario.physics)
    model = build_linear_model(scenario.gearset, params, scenario.model.convention)
    exc = build_excitation(scenario, params)
    w = exc.mesh_frequency_rad_s
    d_amp = -exc.te_harmonics_m[:, 0] * np.exp(1j * exc.mesh_phase_rad)
    g = model.mesh_vectors
    z = model.mean_mesh_stiffness + 1j * w * model.mesh_damping
    dyn = -w**2 * np.diag(model.mass) + 1j * w * model.damping() + model.stiffness()
    q_amp = np.linalg.solve(dyn, -(g.T * z) @ d_amp)
    q0 = static_equilibrium(model, model.static_load * scenario.operating.sun_torque_nm)
    return model.mean_mesh_stiffness * (g @ q0), z * (g @ q_amp + d_amp)


def test_linear_case_equals_the_frequency_response_solution() -> None:
    """Linear time-invariant mesh, harmonic TE: after the transient the response is the FRF's."""
    scenario = linear_case()
    response = simulate_dynamics(scenario)
    mean, amp = steady_state_mesh_forces(scenario)
    t = response.time_s
    w = 2 * np.pi * scenario.operating.mesh_frequency_hz
    exact = mean[:, None] + (amp[:, None] * np.exp(1j * w * t)[None, :]).imag
    got = np.vstack([response.mesh_force_sp_n, response.mesh_force_rp_n])
    err = np.abs(got - exact).max(axis=1) / np.abs(amp)
    assert err.max() < 1e-3


def test_halving_the_step_changes_mesh_forces_by_less_than_a_tenth_of_a_percent() -> None:
    """The default step is converged: dt/2 moves every mesh force by < 0.1 % of its swing."""
    base = scenario_with(sensor={"duration_s": 0.3})
    coarse = simulate_dynamics(base)
    fine = simulate_dynamics(scenario_with(sensor={"duration_s": 0.3},
                                           model={"step_s": coarse.step_s / 2}))
    for a, b in ((coarse.mesh_force_sp_n, fine.mesh_force_sp_n),
                 (coarse.mesh_force_rp_n, fine.mesh_force_rp_n)):
        assert (np.abs(a - b).max(axis=1) / np.ptp(a, axis=1)).max() < 1e-3


def test_a_start_up_longer_than_one_chunk_gives_the_same_record() -> None:
    """Once the start-up has decayed the record cannot depend on its length: a transient of
    0.2 s (one chunk of integrator steps) and of 0.4 s (more than one) give the same mesh forces.

    The kept record once came out shifted when the dropped start-up spanned several chunks.
    """
    short = simulate_dynamics(scenario_with(sensor={"duration_s": 0.1}, model={"transient_s": 0.2}))
    long = simulate_dynamics(scenario_with(sensor={"duration_s": 0.1}, model={"transient_s": 0.4}))
    assert long.transient_s / long.step_s > CHUNK_STEPS > short.transient_s / short.step_s
    for a, b in ((short.mesh_force_sp_n, long.mesh_force_sp_n),
                 (short.mesh_force_rp_n, long.mesh_force_rp_n)):
        assert (np.abs(a - b).max(axis=1) / np.ptp(a, axis=1)).max() < 1e-3


def test_equal_planets_share_the_static_load_equally() -> None:
    """Equally spaced, error-free planets carry T_s/(N r_bs) each; together the sun torque."""
    scenario = scenario_with(
        physics={"transmission_error_sp_um": 0.0, "transmission_error_rp_um": 0.0,
                 "mesh_stiffness_variation_sp_n_per_m": 0.0,
                 "mesh_stiffness_variation_rp_n_per_m": 0.0},
        sensor={"duration_s": 0.1}, faults=NO_FAULTS)
    response = simulate_dynamics(scenario)
    r_bs = resolve_physics(scenario.gearset).sun.base_radius_m
    mean_sp = response.mesh_force_sp_n.mean(axis=1)
    np.testing.assert_allclose(mean_sp, mean_sp[0], rtol=1e-9)
    assert mean_sp.sum() == pytest.approx(scenario.operating.sun_torque_nm / r_bs, rel=1e-9)
    np.testing.assert_allclose(response.mesh_force_rp_n.mean(axis=1), mean_sp, rtol=1e-9)


def test_time_varying_meshes_still_share_the_mean_load_equally() -> None:
    """With TE and stiffness variation but no errors the mean forces stay equal (in-phase set)."""
    response = simulate_dynamics(scenario_with(sensor={"duration_s": 0.35}, faults=NO_FAULTS))
    mean_sp = response.mesh_force_sp_n.mean(axis=1)
    np.testing.assert_allclose(mean_sp, mean_sp.mean(), rtol=1e-4)


def test_paper_off_resonance_case_never_separates() -> None:
    """Section 3.1: at 400 Hz and 500 N m the set is linear time-varying, no tooth separation."""
    response = simulate_dynamics(scenario_with(sensor={"duration_s": 0.5}))
    assert not response.tooth_separation


def test_large_transmission_error_at_light_load_separates() -> None:
    """20 um of TE against 0.1 um of static deflection (20 N m) must open the meshes."""
    response = simulate_dynamics(scenario_with(
        operating={"sun_torque_nm": 20.0}, physics={"transmission_error_sp_um": 20.0},
        sensor={"duration_s": 0.1}, faults=NO_FAULTS))
    assert response.contact_loss_fraction[:4].min() > 0.1


def test_resonance_separates_what_off_resonance_does_not() -> None:
    """Same TE and load: at the 2725 Hz rotational mode the ring meshes lose contact, at 400 Hz not."""
    def run(mesh_hz: float):
        return simulate_dynamics(scenario_with(
            operating={"mesh_frequency_hz": mesh_hz}, sensor={"duration_s": 0.1},
            faults=NO_FAULTS))
    assert run(2725.0).contact_loss_fraction.max() > 0.05
    assert not run(400.0).tooth_separation


def test_separation_switch_off_keeps_the_model_linear() -> None:
    """tooth_separation = false never zeroes a mesh force, even where contact would be lost."""
    response = simulate_dynamics(scenario_with(
        operating={"sun_torque_nm": 20.0}, physics={"transmission_error_sp_um": 20.0},
        model={"tooth_separation": False}, sensor={"duration_s": 0.05}, faults=NO_FAULTS))
    assert not response.tooth_separation and response.mesh_force_sp_n.min() < 0.0


def test_rigid_body_mode_does_not_drift() -> None:
    """Balanced torques and mesh forces orthogonal to the free rotation: it stays at zero.

    What remains is round-off accumulated within one chunk between projections: it depends on the
    machine's floating-point units (1.4e-8 of the largest displacement on one machine, under 1e-8
    on another), so the bound is 1e-7, and the real check is the second: it does not grow.
    """
    scenario = scenario_with(sensor={"duration_s": 0.5})
    response = simulate_dynamics(scenario, displacements=True)
    params = resolve_physics(scenario.gearset, scenario.physics)
    model = build_linear_model(scenario.gearset, params, scenario.model.convention)
    rigid = model.rigid_body_modes()
    drift = np.abs(rigid @ ((rigid.T * model.mass) @ response.displacement_m)).max(axis=0)
    quarter = drift.size // 4
    assert drift.max() < 1e-7 * np.abs(response.displacement_m).max()
    assert drift[-quarter:].max() <= 2.0 * drift[:quarter].max()


def test_step_follows_the_highest_mode_and_the_output_rate() -> None:
    """dt <= 2/omega_max and the integrator rate is a whole multiple (>= 2) of the output rate."""
    dt, m = choose_step(13_765.0, 20_000.0)
    assert dt <= 2.0 / (2 * np.pi * 13_765.0) and m >= 2
    assert dt * m * 20_000.0 == pytest.approx(1.0)


def test_transient_lasts_until_the_slowest_mode_has_decayed_to_1e4() -> None:
    """The dropped start-up is ln(1e4)/sigma_min: a few tens of ms for 5 % mesh damping."""
    scenario = scenario_with()
    params = resolve_physics(scenario.gearset, scenario.physics)
    model = build_linear_model(scenario.gearset, params)
    assert 0.005 < transient_duration(model) < 1.0


@pytest.mark.parametrize("fixed", ["sun", "carrier"])
def test_every_held_member_loads_the_meshes_with_the_sun_torque(fixed: str) -> None:
    """Sun or carrier held: the driven member still puts T_s/(N r_bs) on every sun mesh."""
    scenario = scenario_with(
        gearset={"sun_teeth": 41, "planet_teeth": 19, "ring_teeth": 79, "n_planets": 4,
                 "fixed": fixed, "planet_angles_deg": None},
        operating={"mesh_frequency_hz": 410.0}, sensor={"duration_s": 0.1}, faults=NO_FAULTS)
    response = simulate_dynamics(scenario)
    r_bs = resolve_physics(scenario.gearset).sun.base_radius_m
    expected = scenario.operating.sun_torque_nm / (4 * r_bs)
    np.testing.assert_allclose(response.mesh_force_sp_n.mean(axis=1), expected, rtol=1e-3)
    np.testing.assert_allclose(response.mesh_force_rp_n.mean(axis=1), expected, rtol=1e-3)
