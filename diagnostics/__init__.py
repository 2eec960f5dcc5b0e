"""Diagnostics of planetary gearbox vibration: order analysis and fault attribution.

The public API (imported on first use, so that ``import diagnostics.errors`` stays fast)::

    from diagnostics import read_recording, gear_context, diagnose

    recording = read_recording("run.mcap")
    diagnosis = diagnose(recording, gear_context(recording))
    print(diagnosis.report.model_dump_json(indent=2))

Subpackages: :mod:`diagnostics.recordings` (the ``Recording`` type and its file formats),
:mod:`diagnostics.orders` (tachometer, order tracking, spectra, synchronous averages,
indicators), :mod:`diagnostics.attribution` (sideband families and their attribution).
"""

from diagnostics.lazy_exports import lazy_exports

_EXPORTS = {
    # the gear set and its kinematics
    "GearSet": "diagnostics.kinematics",
    "OperatingPoint": "diagnostics.kinematics",
    "MemberSpeeds": "diagnostics.kinematics",
    "CharacteristicOrders": "diagnostics.kinematics",
    "GeometryWarning": "diagnostics.kinematics",
    "member_speeds": "diagnostics.kinematics",
    # the rest of the machine: further stages and known lines
    "MachineDescription": "diagnostics.known_lines",
    "KnownLine": "diagnostics.known_lines",
    "known_lines": "diagnostics.known_lines",
    # recordings
    "Recording": "diagnostics.recordings.recording",
    "read_recording": "diagnostics.recordings.file_io",
    "write_recording": "diagnostics.recordings.file_io",
    "recording_to_bytes": "diagnostics.recordings.file_io",
    "sniff_format": "diagnostics.recordings.sources",
    # the diagnosis
    "diagnose": "diagnostics.diagnosis",
    "gear_context": "diagnostics.diagnosis",
    "GearContext": "diagnostics.diagnosis",
    "Diagnosis": "diagnostics.diagnosis",
    "DiagnosisSettings": "diagnostics.settings",
    "DEFAULT_SETTINGS": "diagnostics.settings",
    "planet_pass_windows": "diagnostics.planet_pass",
    "diagnose_segments": "diagnostics.segmented",
    # the report
    "DiagnosisReport": "diagnostics.report",
    "RecordSummary": "diagnostics.report",
    "OrdersUsed": "diagnostics.report",
    "Attribution": "diagnostics.report",
    "Evidence": "diagnostics.report",
    "FamilySummary": "diagnostics.report",
    "KnownLineSummary": "diagnostics.report",
    # errors
    "InputError": "diagnostics.errors",
    "RecordingError": "diagnostics.errors",
    "InsufficientDataError": "diagnostics.errors",
}

__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
