"""The dynamic model of a planetary gear set and the fixed sensor that records it.

Public names (the rest is internal)::

    from simulator import load_scenario, natural_modes, resolve_physics, simulate_recording
    from simulator import generate_dataset, load_dataset_spec     # datasets (docs/datasets.md)

    scenario = load_scenario("examples/healthy.toml")
    record = simulate_recording(scenario, duration_s=4.2)
    modes = natural_modes(scenario.gearset, resolve_physics(scenario.gearset, scenario.physics))

Names are imported on first use (PEP 562): ``import simulator`` loads nothing heavy, so the
command line stays fast; ``from simulator import X`` loads only X's module.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from diagnostics.lazy_exports import lazy_exports

if TYPE_CHECKING:
    from simulator.dataset import (
        DatasetResult,
        DatasetSpec,
        DrawnRecording,
        dataset_spec_from_dict,
        draw_recording,
        generate_dataset,
        load_dataset_spec,
        read_manifest,
    )
    from simulator.dynamics import simulate_dynamics
    from simulator.examples import shipped_scenario
    from simulator.integrator import DynamicResponse
    from simulator.modes import Mode, natural_modes
    from simulator.parameters import PhysicalParameters, resolve_physics
    from simulator.recording import check_record, ground_truth, simulate_recording
    from simulator.scenario import Fault, Scenario, load_scenario, read_tables, scenario_from_dict

#: Public name -> the module that defines it.
_SOURCES = {
    "Scenario": "simulator.scenario",
    "Fault": "simulator.scenario",
    "load_scenario": "simulator.scenario",
    "scenario_from_dict": "simulator.scenario",
    "read_tables": "simulator.scenario",
    "resolve_physics": "simulator.parameters",
    "PhysicalParameters": "simulator.parameters",
    "natural_modes": "simulator.modes",
    "Mode": "simulator.modes",
    "simulate_dynamics": "simulator.dynamics",
    "DynamicResponse": "simulator.integrator",
    "simulate_recording": "simulator.recording",
    "check_record": "simulator.recording",
    "ground_truth": "simulator.recording",
    "shipped_scenario": "simulator.examples",
    "DatasetSpec": "simulator.dataset.spec",
    "DatasetResult": "simulator.dataset.runner",
    "DrawnRecording": "simulator.dataset.draw",
    "dataset_spec_from_dict": "simulator.dataset.spec",
    "draw_recording": "simulator.dataset.draw",
    "generate_dataset": "simulator.dataset.runner",
    "load_dataset_spec": "simulator.dataset.spec",
    "read_manifest": "simulator.dataset.manifest",
}

__all__ = [
    "DatasetResult",
    "DatasetSpec",
    "DrawnRecording",
    "DynamicResponse",
    "Fault",
    "Mode",
    "PhysicalParameters",
    "Scenario",
    "check_record",
    "dataset_spec_from_dict",
    "draw_recording",
    "generate_dataset",
    "ground_truth",
    "load_dataset_spec",
    "load_scenario",
    "natural_modes",
    "read_manifest",
    "read_tables",
    "resolve_physics",
    "scenario_from_dict",
    "shipped_scenario",
    "simulate_dynamics",
    "simulate_recording",
]

__getattr__, __dir__ = lazy_exports(__name__, _SOURCES)
