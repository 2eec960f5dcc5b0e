"""The service's small pieces on their own: settings from the environment, the key check, table
parsing, the simulation bounds."""

from __future__ import annotations

import pytest

from diagnostics.errors import InputError
from service.http.dependencies import key_matches
from service.http.jobs import SimulationBounds, check_simulation_bounds
from service.http.routes.common import parse_tables
from service.http.settings import MB, ServiceSettings
from simulator.scenario import scenario_from_dict
from tests.service.http.conftest import scenario_data


def test_settings_default_when_no_variable_is_set() -> None:
    s = ServiceSettings.from_env({})
    assert s.api_keys == () and s.max_upload_mb == 64 and s.max_upload_bytes == 64 * MB
    assert s.workers >= 1 and s.queue_limit == 32 and s.warmup
    assert s.upload_min_rate_kb_s == 16 and s.upload_grace_s == 5


def test_hostile_client_defaults_follow_the_workers_and_the_machine() -> None:
    """Per-client limit 2 x workers (at least 4), one place in eight reserved, the memory cap
    0.8 x memory / (workers + 1), recycling at 3/4 of the cap but at most 1 GiB."""
    from service.http.settings import machine_memory_bytes

    two = ServiceSettings.from_env({"SIDEBANDS_WORKERS": "2"})
    assert (two.client_limit, two.places, two.places_reserved) == (4, 34, 4)
    eight = ServiceSettings.from_env({"SIDEBANDS_WORKERS": "8", "SIDEBANDS_QUEUE_LIMIT": "4"})
    assert (eight.client_limit, eight.places_reserved) == (16, 1)
    total = machine_memory_bytes()
    assert total and two.worker_memory_bytes == int(0.8 * total / 3)
    capped = ServiceSettings.from_env({"SIDEBANDS_WORKER_MEMORY_MB": "800"})
    assert capped.worker_memory_bytes == 800 * MB and capped.worker_recycle_bytes == 600 * MB
    big = ServiceSettings.from_env({"SIDEBANDS_WORKER_MEMORY_MB": "4096"})
    assert big.worker_recycle_bytes == 1024 * MB
    off = ServiceSettings.from_env({"SIDEBANDS_WORKER_MEMORY_MB": "0",
                                    "SIDEBANDS_WORKER_RECYCLE_MB": "0"})
    assert off.worker_memory_bytes is None and off.worker_recycle_bytes is None


def test_settings_read_every_variable() -> None:
    s = ServiceSettings.from_env({
        "SIDEBANDS_API_KEYS": " alpha, beta ,,", "SIDEBANDS_MAX_UPLOAD_MB": "0.5",
        "SIDEBANDS_REQUEST_TIMEOUT_S": "7.5", "SIDEBANDS_WORKERS": "3",
        "SIDEBANDS_QUEUE_LIMIT": "0", "SIDEBANDS_SPOOL_DIR": "/tmp/spool",
        "SIDEBANDS_MAX_SIMULATION_S": "5", "SIDEBANDS_MAX_SIMULATION_SAMPLES": "1000",
        "SIDEBANDS_MAX_SIMULATION_STEPS": "99", "SIDEBANDS_WORKER_NICE": "0",
        "SIDEBANDS_WARMUP": "0", "SIDEBANDS_UPLOAD_IDLE_TIMEOUT_S": "2.5",
        "SIDEBANDS_UPLOAD_MIN_RATE_KB_S": "2", "SIDEBANDS_UPLOAD_GRACE_S": "0.5",
        "SIDEBANDS_MAX_REQUESTS_PER_CLIENT": "3", "SIDEBANDS_RESERVED_PLACES": "1",
        "SIDEBANDS_WORKER_MEMORY_MB": "700", "SIDEBANDS_WORKER_RECYCLE_MB": "500"})
    assert s.api_keys == ("alpha", "beta") and s.max_upload_bytes == MB // 2
    assert (s.request_timeout_s, s.workers, s.queue_limit) == (7.5, 3, 0)
    assert str(s.spool_dir) == "/tmp/spool" and s.max_simulation_s == 5
    assert (s.max_simulation_samples, s.max_simulation_steps, s.worker_nice) == (1000, 99, 0)
    assert not s.warmup and s.upload_idle_timeout_s == 2.5
    assert s.upload_min_rate_bytes_s == 2048 and s.upload_grace_s == 0.5
    assert (s.client_limit, s.places_reserved) == (3, 1)
    assert (s.worker_memory_bytes, s.worker_recycle_bytes) == (700 * MB, 500 * MB)


@pytest.mark.parametrize(("variable", "value"), [
    ("SIDEBANDS_WORKERS", "two"), ("SIDEBANDS_WORKERS", "0"), ("SIDEBANDS_MAX_UPLOAD_MB", "-1"),
    ("SIDEBANDS_REQUEST_TIMEOUT_S", "inf"), ("SIDEBANDS_WARMUP", "maybe"),
    ("SIDEBANDS_UPLOAD_IDLE_TIMEOUT_S", "0"), ("SIDEBANDS_UPLOAD_MIN_RATE_KB_S", "0"),
    ("SIDEBANDS_MAX_REQUESTS_PER_CLIENT", "0"), ("SIDEBANDS_WORKER_MEMORY_MB", "-5")])
def test_a_bad_variable_is_named_with_its_value(variable: str, value: str) -> None:
    with pytest.raises(InputError) as caught:
        ServiceSettings.from_env({variable: value})
    assert caught.value.where == variable and value in str(caught.value)


def test_an_empty_key_list_means_no_keys() -> None:
    assert ServiceSettings.from_env({"SIDEBANDS_API_KEYS": ""}).api_keys == ()


def test_key_check_accepts_exactly_the_configured_keys() -> None:
    keys = ("key-one", "key-two")
    assert key_matches("key-two", keys) and key_matches("key-one", keys)
    assert not key_matches("key-on", keys) and not key_matches("key-one ", keys)
    assert not key_matches("", keys) and not key_matches("KEY-ONE", keys)
    assert not key_matches("ключ", keys)


def test_tables_parse_from_json_or_toml() -> None:
    as_json = parse_tables('{"gearset": {"sun_teeth": 80}}', "gearset")
    as_toml = parse_tables("[gearset]\nsun_teeth = 80\n", "gearset")
    assert as_json == as_toml == {"gearset": {"sun_teeth": 80}}


@pytest.mark.parametrize("text", ['{"gearset": ', "[gearset\n", "[1, 2]", '"text"'])
def test_unparsable_tables_name_the_field(text: str) -> None:
    with pytest.raises(InputError) as caught:
        parse_tables(text, "gearset")
    assert caught.value.where == "gearset"


BOUNDS = SimulationBounds(max_duration_s=10.0, max_samples=300_000, max_steps=5_000_000)


def test_a_simulation_within_the_bounds_passes() -> None:
    check_simulation_bounds(scenario_from_dict(scenario_data("paper", [])), BOUNDS)


@pytest.mark.parametrize(("duration_s", "mesh_forces", "words"), [
    (11.0, False, "longer than this service simulates (10 s)"),
    (10.0, True, "more than this service writes (300000)"),
])
def test_a_simulation_past_the_bounds_says_what_fits(duration_s: float, mesh_forces: bool,
                                                     words: str) -> None:
    """10 s at 12 kHz with the 8 mesh forces of 4 planets is 10 channels x 120 000 samples."""
    scenario = scenario_from_dict(scenario_data("paper", [], duration_s=duration_s))
    with pytest.raises(InputError) as caught:
        check_simulation_bounds(scenario, BOUNDS, mesh_forces=mesh_forces)
    assert words in str(caught.value) and caught.value.where == "sensor.duration_s"


def test_integrator_steps_are_bounded_with_the_transient() -> None:
    """The work is the integrator steps, start-up transient included: a bound of 1e4 steps
    refuses even a short record, naming the transient and the step."""
    scenario = scenario_from_dict(scenario_data("paper", [], duration_s=0.5))
    with pytest.raises(InputError) as caught:
        check_simulation_bounds(scenario, SimulationBounds(10.0, 300_000, 10_000))
    assert "integrator steps" in str(caught.value) and "transient" in str(caught.value)
