"""The held member as a kinematic constraint (``[physics] held_member = "constraint"``).

Section 2.1 holds a member by "a large value" of its torsional support ``k_u``. The constraint is
the limit ``k_u -> infinity``: the held rotation ``u = 0`` leaves the model. The modes below the
support mode then converge to the constrained ones as ``O(1/k_u)`` (the support spring is in series
with the meshes, so a mode that turns the held member against them is softened by
``k_mesh/k_u``), and so do the mesh forces. Whether the constraint is the default follows from
the check on the paper's cases against the default spring (``DEFAULT_HELD_MEMBER``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from diagnostics.errors import InputError
from simulator.dynamics import simulate_dynamics
from simulator.model import RING, U, build_linear_model, dof, n_dof
from simulator.modes import eigen_solution, natural_modes
from simulator.parameters import (
    DEFAULT_BEARING_STIFFNESS_N_PER_M,
    DEFAULT_HELD_MEMBER,
    HELD_TORSIONAL_STIFFNESS_N_PER_M,
    resolve_physics,
)
from simulator.scenario import MemberPhysics, Scenario, load_scenario
from tests.simulator.conftest import scenario_with

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "paper"
#: One scenario per gear set of the paper's cases (80/30/140 equally spaced; 73/26/125 unequally).
GEARSETS = ["fig04-05-planet-am.toml", "fig19a-experiment-am.toml"]
#: The brief's bounds: natural frequencies below 6 kHz within 0.1 %, mesh forces within 1e-3
#: of their swing.
FREQUENCY_LIMIT_HZ = 6000.0
FREQUENCY_RTOL = 1e-3
FORCE_RTOL = 1e-3


def held(scenario: Scenario, member: str, ku: float | None = None) -> Scenario:
    """The scenario with the held member on a spring (``ku`` when given) or constrained."""
    physics = scenario.physics.model_copy(update={"held_member": member})
    if ku is not None:
        k = DEFAULT_BEARING_STIFFNESS_N_PER_M["ring"]
        ring = (physics.ring or MemberPhysics()).model_copy(update={"bearing_stiffness_n_per_m": (k, k, ku)})
        physics = physics.model_copy(update={"ring": ring})
    return scenario.model_copy(update={"physics": physics})


def frequencies_hz(scenario: Scenario) -> np.ndarray:
    params = resolve_physics(scenario.gearset, scenario.physics, scenario.model.harmonics)
    return eigen_solution(build_linear_model(scenario.gearset, params,
                                             scenario.model.convention))[0]


def low_frequency_deviation(scenario: Scenario, ku: float | None = None) -> float:
    """Largest relative distance of the spring model's modes below 6 kHz from the constraint's."""
    constrained = frequencies_hz(held(scenario, "constraint"))
    spring = frequencies_hz(held(scenario, "spring", ku))
    low = (constrained > 0.0) & (constrained < FREQUENCY_LIMIT_HZ)
    # Same ordering below the support mode: the spring model has one mode more, at the top.
    return float((np.abs(spring[:-1][low] - constrained[low]) / constrained[low]).max())


def mesh_forces(scenario: Scenario, duration_s: float) -> tuple[np.ndarray, float]:
    response = simulate_dynamics(scenario, duration_s=duration_s)
    return np.vstack([response.mesh_force_sp_n, response.mesh_force_rp_n]), response.step_s


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return load_scenario(EXAMPLES / GEARSETS[0])


def test_constraint_removes_the_held_rotation(paper: Scenario) -> None:
    """u_r = 0 is dropped: 3(N+3) - 1 coordinates, the held member's ku nowhere in the matrices."""
    scenario = held(paper, "constraint")
    params = resolve_physics(scenario.gearset, scenario.physics)
    model = build_linear_model(scenario.gearset, params, scenario.model.convention)
    n = scenario.gearset.n_planets
    assert model.mass.size == n_dof(n) - 1
    assert dof(RING, U) not in model.coordinates
    assert model.stiffness().max() < HELD_TORSIONAL_STIFFNESS_N_PER_M


def test_constraint_has_no_support_mode(paper: Scenario) -> None:
    """The spring's highest mode is the ring turning against its support (13.8 kHz); it is gone,
    and the constrained model's modes add up to 3(N+3) - 1."""
    spring = frequencies_hz(held(paper, "spring"))
    constrained = frequencies_hz(held(paper, "constraint"))
    assert spring.max() > 13_000.0
    assert constrained.max() < 10_000.0
    modes = natural_modes(paper.gearset, resolve_physics(paper.gearset,
                                                         held(paper, "constraint").physics))
    assert sum(m.multiplicity for m in modes) == n_dof(paper.gearset.n_planets) - 1


def test_equally_spaced_structure_survives_the_constraint(paper: Scenario) -> None:
    """Holding the ring rigidly keeps the cyclic symmetry: N = 4 gives translational pairs and
    one planet frequency of multiplicity N - 3, and no mixed modes."""
    modes = natural_modes(paper.gearset, resolve_physics(paper.gearset,
                                                         held(paper, "constraint").physics))
    kinds = {m.type for m in modes}
    assert "mixed" not in kinds
    assert all(m.multiplicity == 2 for m in modes if m.type == "translational")
    assert [m.multiplicity for m in modes if m.type == "planet"] == [1] * 3


@pytest.mark.parametrize("name", GEARSETS)
def test_modes_converge_to_the_constraint_as_one_over_ku(name: str) -> None:
    """The support spring softens every mode that turns the held member by ~k_mesh/k_u: ten times
    the stiffness brings the modes below 6 kHz ten times closer to the constrained ones, and 100
    times the default support (5e12 N/m) is within 0.1 % of them."""
    scenario = load_scenario(EXAMPLES / name)
    ku = HELD_TORSIONAL_STIFFNESS_N_PER_M
    near, nearer = low_frequency_deviation(scenario, 10 * ku), low_frequency_deviation(scenario,
                                                                                     100 * ku)
    assert 8.0 < near / nearer < 12.0
    assert nearer < FREQUENCY_RTOL


def test_mesh_forces_converge_to_the_constraint(paper: Scenario) -> None:
    """A support 100 times stiffer than the default (5e12 N/m), same step: the mesh forces of the
    spring model are the constraint's to well under 1e-3 of their swing."""
    spring, dt = mesh_forces(held(paper, "spring", 100 * HELD_TORSIONAL_STIFFNESS_N_PER_M), 0.1)
    stepped = paper.model.model_copy(update={"step_s": dt})
    constrained, dt_c = mesh_forces(held(paper, "constraint").model_copy(
        update={"model": stepped}), 0.1)
    assert dt_c == pytest.approx(dt)
    deviation = np.abs(constrained - spring).max(axis=1) / np.ptp(spring, axis=1)
    assert deviation.max() < 0.1 * FORCE_RTOL


@pytest.mark.parametrize("name", GEARSETS)
def test_default_follows_the_check_against_the_default_spring(name: str) -> None:
    """The constraint is the default only if, against the default support (5e10 N/m, 23 times the
    summed ring-mesh stiffness), every mode below 6 kHz is within 0.1 %. It is not: the first
    rotational mode turns the ring against its support and moves by 1.2 % (bench/constraint.py
    also checks the mesh forces)."""
    deviation = low_frequency_deviation(load_scenario(EXAMPLES / name))
    assert DEFAULT_HELD_MEMBER == "spring" or deviation <= FREQUENCY_RTOL


def test_default_is_what_resolve_physics_uses(paper: Scenario) -> None:
    """Without ``held_member`` the scenario gets ``DEFAULT_HELD_MEMBER``."""
    assert paper.physics.held_member is None
    assert resolve_physics(paper.gearset, paper.physics).held_member == DEFAULT_HELD_MEMBER


@pytest.mark.parametrize("fixed", ["sun", "carrier"])
def test_every_held_member_can_be_constrained(fixed: str) -> None:
    """Sun or carrier held rigidly: the driven member still puts T_s/(N r_bs) on every mesh, and
    the held rotation stays exactly zero in the displacements."""
    scenario = scenario_with(
        gearset={"sun_teeth": 41, "planet_teeth": 19, "ring_teeth": 79, "n_planets": 4,
                 "fixed": fixed, "planet_angles_deg": None},
        operating={"mesh_frequency_hz": 410.0}, sensor={"duration_s": 0.05},
        physics={"held_member": "constraint"}, faults=[])
    response = simulate_dynamics(scenario, displacements=True)
    r_bs = resolve_physics(scenario.gearset).sun.base_radius_m
    expected = scenario.operating.sun_torque_nm / (4 * r_bs)
    np.testing.assert_allclose(response.mesh_force_sp_n.mean(axis=1), expected, rtol=1e-3)
    np.testing.assert_allclose(response.mesh_force_rp_n.mean(axis=1), expected, rtol=1e-3)
    member = {"sun": 2, "carrier": 0}[fixed]
    assert response.displacement_m.shape[0] == n_dof(4)
    assert not response.displacement_m[dof(member, U)].any()


def test_unknown_held_member_names_the_key() -> None:
    """Only "spring" and "constraint" exist; anything else is refused naming physics.held_member."""
    with pytest.raises(InputError, match="physics.held_member"):
        scenario_with(physics={"held_member": "rigid"})
