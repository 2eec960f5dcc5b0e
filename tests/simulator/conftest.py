"""Shared scenario builders for the simulator tests."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any

import pytest

from simulator.scenario import Scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[2]
#: The contract's example as the repository carries it (its tables unchanged, a longer header),
#: so the tests run in any clone; ``test_contract_example_is_copied_unchanged`` checks it against
#: the contract itself where the contract directory sits beside the clone.
PAPER_FIG04 = ROOT / "examples" / "paper" / "fig04-05-planet-am.toml"
CONTRACT_FIG04 = ROOT.parent / "shared" / "contract" / "paper-fig04-planet-am.toml"


def paper_fig04_dict() -> dict[str, Any]:
    """The contract's paper example (Figs. 4-5) as a mutable mapping."""
    with PAPER_FIG04.open("rb") as fh:
        return tomllib.load(fh)


def scenario_with(base: dict[str, Any] | None = None, **tables: dict[str, Any]) -> Scenario:
    """A copy of ``base`` (default: the paper example) with tables updated key by key."""
    data = copy.deepcopy(base or paper_fig04_dict())
    for name, update in tables.items():
        if name == "faults":
            data["faults"] = update
        else:
            table = data.setdefault(name, {})
            table.update(update)
            for key in [k for k, v in update.items() if v is None]:
                table.pop(key)
    return scenario_from_dict(data)


@pytest.fixture
def paper_fig04() -> Scenario:
    return scenario_from_dict(paper_fig04_dict())
