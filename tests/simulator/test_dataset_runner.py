"""Datasets on dask.distributed: a LocalCluster and a real scheduler give the same files, the
manifest describes them, a second run writes nothing, a failed recording does not stop the rest."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from diagnostics.recordings.file_io import read_recording
from simulator.dataset import generate_dataset, load_dataset_spec, read_manifest
from simulator.dataset.runner import DATASET_JSON, DONE_DIR
from tests.conftest import SMALL_SPEC

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")


def _files(folder: Path) -> dict[str, bytes]:
    """Every file of a dataset folder (done markers included) by its relative path."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _stats(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in folder.rglob("*")}


def test_a_local_cluster_and_a_real_scheduler_write_identical_datasets(
        small_spec: Path, local_client: object, reference_dataset: Path, tmp_path: Path) -> None:
    """The same spec and seed give byte-identical recordings, manifests and dataset.json whether
    two LocalCluster workers or two `dask worker` processes made them: every recording is drawn
    from the spec, the seed and its index alone, never from which worker ran it or when."""
    result = generate_dataset(load_dataset_spec(small_spec), tmp_path / "local",
                              client=local_client)
    assert result.written == 12 and result.failed == 0
    assert _files(tmp_path / "local") == _files(reference_dataset)


def test_the_manifest_agrees_with_the_files(reference_dataset: Path) -> None:
    """Each manifest row names a recording whose size and SHA-256 it gives and whose scenario
    carries the row's labels (member, planet, run-out, tooth counts); CSV and Parquet agree."""
    rows = read_manifest(reference_dataset)
    assert [r["index"] for r in rows] == list(range(12))
    healthy = 0
    for row in rows:
        assert row["status"] == "ok" and row["error"] is None
        path = reference_dataset / row["file"]
        assert path.stat().st_size == row["bytes"]
        assert hashlib.sha256(path.read_bytes()).hexdigest() == row["sha256"]
        record = read_recording(path)
        gearset = record.scenario["gearset"]
        faults = record.scenario["faults"]
        assert (row["sun_teeth"], row["planet_teeth"], row["ring_teeth"]) == (
            gearset["sun_teeth"], gearset["planet_teeth"], gearset["ring_teeth"])
        assert row["n_planets"] == len(gearset["planet_angles_deg"])
        assert record.n_samples == round(row["duration_s"] * row["sample_rate_hz"])
        if row["fault_member"] == "healthy":
            healthy += 1
            assert faults == []
        else:
            assert [(f["member"], f["planet"], f["runout_um"]) for f in faults] == [
                (row["fault_member"], row["fault_planet"], row["runout_um"])]
    assert healthy == round(12 * 0.25)
    csv_lines = (reference_dataset / "manifest.csv").read_text().splitlines()
    assert len(csv_lines) == 13 and csv_lines[0].split(",")[:3] == ["index", "file", "status"]
    summary = json.loads((reference_dataset / DATASET_JSON).read_text())
    assert summary["seed"] == 7 and summary["counts"]["recordings"] == 12
    assert summary["counts"]["healthy"] == healthy and summary["counts"]["failed"] == 0


def test_a_second_run_writes_nothing(small_spec: Path, reference_dataset: Path,
                                     dask_scheduler: str) -> None:
    """Over a complete folder every recording's done marker matches its draw and its files, so
    nothing is simulated or written: every file keeps its inode and modification time."""
    before = _stats(reference_dataset)
    result = generate_dataset(load_dataset_spec(small_spec), reference_dataset,
                              scheduler=dask_scheduler)
    assert (result.written, result.skipped, result.failed) == (0, 12, 0)
    assert result.files_written == []
    assert _stats(reference_dataset) == before


def test_a_changed_recording_is_made_again(small_spec: Path, dask_scheduler: str,
                                           reference_dataset: Path, tmp_path: Path) -> None:
    """A recording whose bytes no longer match its done marker (a truncated copy, a bit flip) is
    not complete: the next run makes it again, identical to the original, and only it."""
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(reference_dataset, folder)
    damaged = folder / "000003.mcap"
    damaged.write_bytes(damaged.read_bytes()[:-100])
    result = generate_dataset(load_dataset_spec(small_spec), folder, scheduler=dask_scheduler)
    assert (result.written, result.skipped) == (1, 11)
    assert damaged.read_bytes() == (reference_dataset / "000003.mcap").read_bytes()


def test_a_recording_that_cannot_be_made_is_reported_and_the_rest_go_on(
        local_client: object, tmp_path: Path) -> None:
    """A sample rate drawn too low to record the drawn mesh frequency (400 Hz keeps only
    frequencies below about 180 Hz; the mesh is at 200-300 Hz) is refused by the simulator's
    record check: those recordings are manifest rows with status "failed" and the reason, no
    file, while the recordings drawn at 2 kHz are made."""
    text = SMALL_SPEC.replace("count = 12", "count = 8").replace(
        "sample_rate_hz = 2000.0", "sample_rate_hz = {choice = [2000.0, 400.0]}")
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(text)
    result = generate_dataset(load_dataset_spec(spec_path), tmp_path / "out", client=local_client)
    rows = result.rows
    failed = [r for r in rows if r["status"] == "failed"]
    made = [r for r in rows if r["status"] == "ok"]
    assert failed and made and result.failed == len(failed)
    for row in failed:
        assert row["sensor.sample_rate_hz"] == 400.0
        assert "sensor.sample_rate_hz" in row["error"] and "mesh frequency" in row["error"]
        assert not (tmp_path / "out" / row["file"]).exists()
    for row in made:
        assert row["sensor.sample_rate_hz"] == 2000.0
        assert (tmp_path / "out" / row["file"]).stat().st_size == row["bytes"]
    assert [r["status"] for r in read_manifest(tmp_path / "out")] == [r["status"] for r in rows]
    assert sorted((tmp_path / "out" / DONE_DIR).iterdir()) == sorted(
        tmp_path / "out" / DONE_DIR / (r["file"].split(".")[0] + ".json") for r in made)


def test_csv_recordings_come_with_their_side_files(local_client: object, tmp_path: Path) -> None:
    """format = "csv" writes NNNNNN.csv and its NNNNNN.json side file with the drawn scenario."""
    text = SMALL_SPEC.replace("count = 12", 'count = 2\nformat = "csv"')
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(text)
    result = generate_dataset(load_dataset_spec(spec_path), tmp_path / "out", client=local_client)
    assert [r["file"] for r in result.rows] == ["000000.csv", "000001.csv"]
    for row in result.rows:
        side = json.loads((tmp_path / "out" / row["file"].replace(".csv", ".json")).read_text())
        assert side["scenario"]["gearset"]["sun_teeth"] == row["sun_teeth"]
        assert read_recording(tmp_path / "out" / row["file"]).n_samples == 2000
