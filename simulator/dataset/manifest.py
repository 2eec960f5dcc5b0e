"""The manifest of a dataset: one row per recording, as ``manifest.csv`` and ``manifest.parquet``.

Columns (contract, "Datasets", and the project's additions; docs/datasets.md): ``index``,
``file``, ``status`` (``"ok"`` | ``"failed"``), ``error``; the ground-truth labels
``fault_member`` (``"healthy"`` | ``"sun"`` | ``"ring"`` | ``"planet"``), ``fault_planet``,
``runout_um``, ``fault_phase_deg``, ``fault_modulation``; the gear set ``sun_teeth``,
``planet_teeth``, ``ring_teeth``, ``n_planets``, ``fixed``; the record ``mesh_frequency_hz``,
``carrier_hz``, ``sample_rate_hz``, ``duration_s``, ``noise_rms_m_s2``, ``speed_drift``,
``noise_seed``; the tachometer ``tachometer_member`` (the member it sits on, ``"input"`` and
``"output"`` resolved; empty without one), ``tachometer_pulses_per_revolution``,
``planet1_offset_deg``; ``attempts`` (draws tried), ``bytes`` and ``sha256`` of the recording file; then
every drawn value under its dotted key (``operating.mesh_frequency_hz``, ``fault.kind``, ...), in
the order the draws first appear.

Both files are written only when their content changes (so a second run over a complete folder
writes nothing), each atomically (:func:`diagnostics.recordings.atomic.atomic_files`). The
Parquet file is written by pyarrow; a column whose values mix numbers and text is stored as text.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

from diagnostics.recordings.atomic import atomic_files
from simulator.dataset.draw import DrawnRecording
from simulator.recording import ground_truth

MANIFEST_CSV = "manifest.csv"
MANIFEST_PARQUET = "manifest.parquet"
#: The fixed columns, in order; the drawn values follow.
COLUMNS = (
    "index", "file", "status", "error",
    "fault_member", "fault_planet", "runout_um", "fault_phase_deg", "fault_modulation",
    "sun_teeth", "planet_teeth", "ring_teeth", "n_planets", "fixed",
    "mesh_frequency_hz", "carrier_hz", "sample_rate_hz", "duration_s", "noise_rms_m_s2",
    "speed_drift", "noise_seed", "tachometer_member", "tachometer_pulses_per_revolution",
    "planet1_offset_deg", "attempts", "bytes", "sha256",
)


#: Parquet types of the fixed columns (the drawn ones are inferred), so that every manifest has
#: the same schema whatever its values (a column of a dataset without failures is still text).
_INT, _REAL, _TEXT = "int64", "float64", "string"
COLUMN_TYPES = {
    "index": _INT, "file": _TEXT, "status": _TEXT, "error": _TEXT, "fault_member": _TEXT,
    "fault_planet": _INT, "runout_um": _REAL, "fault_phase_deg": _REAL, "fault_modulation": _TEXT,
    "sun_teeth": _INT, "planet_teeth": _INT, "ring_teeth": _INT, "n_planets": _INT,
    "fixed": _TEXT, "mesh_frequency_hz": _REAL, "carrier_hz": _REAL, "sample_rate_hz": _REAL,
    "duration_s": _REAL, "noise_rms_m_s2": _REAL, "speed_drift": _REAL, "noise_seed": _INT,
    "tachometer_member": _TEXT, "tachometer_pulses_per_revolution": _INT,
    "planet1_offset_deg": _REAL, "attempts": _INT, "bytes": _INT, "sha256": _TEXT,
}


def manifest_row(draw: DrawnRecording, file: str) -> dict[str, Any]:
    """The manifest row of a drawn recording, before it is made (``status`` from the draw).

    Parameters
    ----------
    draw : DrawnRecording
    file : str
        The recording's file name in the dataset folder.
    """
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(index=draw.index, file=file, status="failed" if draw.error else "ok",
               error=draw.error, attempts=draw.attempts,
               fault_member="healthy" if draw.healthy else None)
    scenario = draw.scenario
    if scenario is not None:
        gs, sensor = scenario.gearset, scenario.sensor
        # The recording's own labels, so that the manifest cannot disagree with them.
        truth = ground_truth(scenario)
        row.update(sun_teeth=gs.sun_teeth, planet_teeth=gs.planet_teeth, ring_teeth=gs.ring_teeth,
                   n_planets=gs.n_planets, fixed=gs.fixed,
                   mesh_frequency_hz=truth["mesh_frequency_hz"], carrier_hz=truth["carrier_hz"],
                   sample_rate_hz=sensor.sample_rate_hz, duration_s=sensor.duration_s,
                   noise_rms_m_s2=sensor.noise_rms_m_s2, speed_drift=sensor.speed_drift,
                   noise_seed=sensor.seed)
        if (tacho := truth["tachometer"]) is not None:
            row.update(tachometer_member=tacho["member"],
                       tachometer_pulses_per_revolution=tacho["pulses_per_revolution"],
                       planet1_offset_deg=tacho["planet1_offset_deg"])
        if scenario.faults:
            fault = scenario.faults[0]
            row.update(fault_member=fault.member, fault_planet=fault.planet,
                       runout_um=fault.runout_um, fault_phase_deg=fault.phase_deg,
                       fault_modulation=fault.modulation)
        else:
            row.update(fault_member="healthy", runout_um=0.0)
    for key, value in draw.drawn.items():
        row[key] = json.dumps(value) if isinstance(value, dict | list) else value
    return row


def manifest_columns(rows: list[dict[str, Any]]) -> list[str]:
    """The fixed columns, then every drawn key in the order it first appears."""
    columns = list(COLUMNS)
    seen = set(columns)
    for row in rows:
        for key in row:
            if key not in seen:
                seen.add(key)
                columns.append(key)
    return columns


def manifest_csv_bytes(rows: list[dict[str, Any]]) -> bytes:
    """The CSV manifest: a header, one row per recording, empty cells for missing values."""
    columns = manifest_columns(rows)
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow(["" if row.get(c) is None else _cell(row[c]) for c in columns])
    return text.getvalue().encode()


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def manifest_parquet_bytes(rows: list[dict[str, Any]]) -> bytes:
    """The Parquet manifest (pyarrow), the same columns as the CSV."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = manifest_columns(rows)
    arrays = {}
    for c in columns:
        values = [row.get(c) for row in rows]
        try:
            kind = COLUMN_TYPES.get(c)
            arrays[c] = pa.array(values, type=None if kind is None else pa.type_for_alias(kind))
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays[c] = pa.array([None if v is None else _cell(v) for v in values],
                                 type=pa.string())
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table(arrays), sink)
    return sink.getvalue().to_pybytes()


def write_if_changed(path: str | os.PathLike[str], content: bytes) -> bool:
    """Write ``content`` atomically unless the file already holds exactly it; whether it wrote."""
    target = Path(path)
    try:
        if target.stat().st_size == len(content) and target.read_bytes() == content:
            return False
    except FileNotFoundError:
        pass
    with atomic_files(target) as (fh,):
        fh.write(content)
    return True


def write_manifest(directory: str | os.PathLike[str], rows: list[dict[str, Any]]) -> list[Path]:
    """Write ``manifest.csv`` and ``manifest.parquet`` where they changed; the files written."""
    folder = Path(directory)
    written = []
    for name, content in ((MANIFEST_CSV, manifest_csv_bytes(rows)),
                          (MANIFEST_PARQUET, manifest_parquet_bytes(rows))):
        if write_if_changed(folder / name, content):
            written.append(folder / name)
    return written


def read_manifest(directory: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The rows of a dataset's ``manifest.parquet`` (as written, one dict per recording)."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(directory) / MANIFEST_PARQUET).to_pylist()
