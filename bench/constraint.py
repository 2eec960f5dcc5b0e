"""The held member as a kinematic constraint against the spring model (issue 12, item 5).

Section 2.1 of Inalpolat & Kahraman (2010) holds a member by "a large value" of its torsional
support ``k_u`` (the default ``5e10 N/m``); ``[physics] held_member = "constraint"`` takes the
limit ``k_u -> infinity`` (``simulator/model.py``). Measured in one run, pinned to one core:

1. The check that decides the default, on every paper case (``examples/paper/*.toml``):
   natural frequencies below 6 kHz within 0.1 % of the spring model's, and mesh forces within
   1e-3 of their swing, ``max |F_c - F_s| / (max F_s - min F_s)`` per mesh over a 0.5 s record
   after the start-up transient, each model at its own default step.
2. The step each model takes (:func:`simulator.integrator.choose_step`) at 20 kHz and 51.2 kHz,
   and the step-halving error of each on the paper case (the project's convergence figure:
   ``dt/2`` must move the mesh forces by less than 1e-3 of their swing).
3. Real-time factor (simulated seconds per wall second) of both models in the same run: the paper
   case (Figs. 4-5, 2 s at 20 kHz, best of 5) and a 30 s record at 51.2 kHz (best of 2), the two models
   interleaved run by run, by wall and by CPU time (the CPU figure is steadier on a shared
   machine); the target is the constraint at least 1.5x faster.

Run: ``.venv/bin/python bench/constraint.py`` (about 1.5 minutes). It exits 0 whatever the
outcome and prints PASS/FAIL per target.
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from simulator.dynamics import simulate_dynamics  # noqa: E402
from simulator.integrator import choose_step  # noqa: E402
from simulator.model import build_linear_model  # noqa: E402
from simulator.modes import eigen_solution  # noqa: E402
from simulator.parameters import resolve_physics  # noqa: E402
from simulator.scenario import Scenario, load_scenario  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "paper"
PAPER = EXAMPLES / "fig04-05-planet-am.toml"
FREQUENCY_LIMIT_HZ = 6000.0
FREQUENCY_RTOL = 1e-3
FORCE_RTOL = 1e-3
CHECK_DURATION_S = 0.5
PAPER_DURATION_S = 2.0
LONG_DURATION_S = 30.0
LONG_RATE_HZ = 51_200.0
TARGET_SPEEDUP = 1.5


def held(scenario: Scenario, member: str, *, step_s: float | None = None,
         sample_rate_hz: float | None = None) -> Scenario:
    """The scenario with ``held_member`` set (and optionally the step or the output rate)."""
    update: dict = {"physics": scenario.physics.model_copy(update={"held_member": member})}
    if step_s is not None:
        update["model"] = scenario.model.model_copy(update={"step_s": step_s})
    if sample_rate_hz is not None:
        update["sensor"] = scenario.sensor.model_copy(update={"sample_rate_hz": sample_rate_hz})
    return scenario.model_copy(update=update)


def frequencies_hz(scenario: Scenario) -> np.ndarray:
    params = resolve_physics(scenario.gearset, scenario.physics, scenario.model.harmonics)
    model = build_linear_model(scenario.gearset, params, scenario.model.convention)
    return eigen_solution(model)[0]


def mesh_forces(scenario: Scenario, duration_s: float) -> tuple[np.ndarray, float]:
    response = simulate_dynamics(scenario, duration_s=duration_s)
    return np.vstack([response.mesh_force_sp_n, response.mesh_force_rp_n]), response.step_s


def force_deviation(a: np.ndarray, reference: np.ndarray) -> float:
    """``max |a - ref| / (max ref - min ref)`` over meshes and samples."""
    return float((np.abs(a - reference).max(axis=1) / np.ptp(reference, axis=1)).max())


def timed(scenario: Scenario, duration_s: float) -> tuple[float, float]:
    """Wall and CPU time (s) of one simulation."""
    wall, cpu = time.perf_counter(), time.process_time()
    simulate_dynamics(scenario, duration_s=duration_s)
    return time.perf_counter() - wall, time.process_time() - cpu


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def check_cases() -> bool:
    """Part 1: the check on every paper case; returns whether all of it passes."""
    print("1. Constraint against the default spring (k_u = 5e10 N/m) on the paper's cases")
    print(f"   {'case':<34} {'worst mode < 6 kHz':>26} {'freq dev':>9} {'force dev':>10}")
    ok = True
    for path in sorted(EXAMPLES.glob("*.toml")):
        scenario = load_scenario(path)
        spring_hz = frequencies_hz(held(scenario, "spring"))
        constrained_hz = frequencies_hz(held(scenario, "constraint"))
        low = (constrained_hz > 0.0) & (constrained_hz < FREQUENCY_LIMIT_HZ)
        dev = np.abs(spring_hz[:-1][low] - constrained_hz[low]) / constrained_hz[low]
        worst = int(np.argmax(dev))
        f_s, _ = mesh_forces(held(scenario, "spring"), CHECK_DURATION_S)
        f_c, _ = mesh_forces(held(scenario, "constraint"), CHECK_DURATION_S)
        fdev = force_deviation(f_c, f_s)
        ok &= dev.max() <= FREQUENCY_RTOL and fdev <= FORCE_RTOL
        mode = f"{spring_hz[:-1][low][worst]:.1f} -> {constrained_hz[low][worst]:.1f} Hz"
        print(f"   {path.stem:<34} {mode:>26} {dev.max():>8.2%} {fdev:>10.2e}")
    print(f"   bounds: frequencies {FREQUENCY_RTOL:.1%}, forces {FORCE_RTOL:g} of the swing: "
          f"{verdict(ok)} (the constraint becomes the default only on PASS)")
    return ok


def steps() -> None:
    """Part 2: the step rule and the step-halving error of each model."""
    print("\n2. Steps (choose_step: dt <= 2/omega_max, integrator rate m f_s, m >= 2)")
    scenario = load_scenario(PAPER)
    for member in ("spring", "constraint"):
        top = frequencies_hz(held(scenario, member)).max()
        cells = []
        for fs in (20_000.0, LONG_RATE_HZ):
            dt, m = choose_step(top, fs)
            cells.append(f"{fs / 1e3:g} kHz: dt {dt * 1e6:.2f} us (m = {m})")
        coarse, dt = mesh_forces(held(scenario, member), CHECK_DURATION_S)
        fine, _ = mesh_forces(held(scenario, member, step_s=dt / 2), CHECK_DURATION_S)
        print(f"   {member:<10} highest mode {top:8.1f} Hz; " + "; ".join(cells)
              + f"; step halving moves the forces by {force_deviation(coarse, fine):.2e}"
              f" of their swing (20 kHz)")


def speed() -> None:
    """Part 3: real-time factors, the two models interleaved run by run (best of ``runs``)."""
    print("\n3. Real-time factor (simulated s per s), one core, both models in this run, "
          "interleaved; wall and CPU time")
    scenario = load_scenario(PAPER)
    simulate_dynamics(scenario, duration_s=0.01)  # load the compiled kernels
    cases = [(f"paper case, {PAPER_DURATION_S:g} s @ 20 kHz, best of 5", scenario,
              PAPER_DURATION_S, 5),
             (f"{LONG_DURATION_S:g} s @ {LONG_RATE_HZ / 1e3:g} kHz, best of 2",
              held(scenario, "spring", sample_rate_hz=LONG_RATE_HZ), LONG_DURATION_S, 2)]
    for name, base, duration, runs in cases:
        best = {m: (np.inf, np.inf) for m in ("spring", "constraint")}
        for _ in range(runs):
            for member in best:
                wall, cpu = timed(held(base, member), duration)
                best[member] = (min(best[member][0], wall), min(best[member][1], cpu))
        print(f"   {name}")
        for kind, i in (("wall", 0), ("CPU", 1)):
            spring, constraint = (duration / best[m][i] for m in ("spring", "constraint"))
            ratio = constraint / spring
            print(f"      {kind:<4} spring {spring:6.2f}x  constraint {constraint:6.2f}x  ratio "
                  f"{ratio:.2f} (target >= {TARGET_SPEEDUP:g}: {verdict(ratio >= TARGET_SPEEDUP)})")


def main() -> int:
    print(f"constraint bench: pinned to core(s) {sorted(os.sched_getaffinity(0))}, 1 thread "
          "(machine may be shared)")
    check_cases()
    steps()
    speed()
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Exception as exc:  # the bench reports, it does not fail the build
        print(f"bench error: {type(exc).__name__}: {exc}")
        sys.exit(0)
