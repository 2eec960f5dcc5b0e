"""Real recordings the project did not make (``../shared/real-data``, beside the repository).

The CWRU bearing rig (Case Western Reserve University bearing data centre, via the repository
``cathysiyu/Mechanical-datasets``) has an induction motor, a torque transducer and a dynamometer,
and no gearbox at all. Declared as a planetary stage driven at the motor's speed, its records
must get no fault: the diagnosis must see that the declared set's mesh lines are missing, and
say so. One setting for all records and all declarations (the defaults).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from diagnostics.diagnosis import diagnose, gear_context
from diagnostics.errors import InsufficientDataError
from diagnostics.recordings.file_io import read_recording

REAL_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "real-data"
CWRU = REAL_DATA / "cwru"

#: (file, drive-end channel, motor speed in rpm), from the data set's README.
RECORDS = [("IR007_0.mat", "X105_DE_time", 1797.0), ("B007_0.mat", "X118_DE_time", 1796.0)]
#: Planetary sets declared on the rig: a profile-shifted 31/31/95 and a standard 20/40/100,
#: 3 planets each, ring fixed, the sun driven by the motor.
DECLARED = [(31, 31, 95), (20, 40, 100)]

pytestmark = pytest.mark.skipif(not CWRU.is_dir(),
                                reason=f"the real recordings are not beside the repository "
                                       f"({CWRU} is absent)")


@pytest.mark.filterwarnings("ignore:Z_r = 95 differs")
@pytest.mark.parametrize("teeth", DECLARED, ids=lambda t: "/".join(map(str, t)))
@pytest.mark.parametrize(("name", "channel", "rpm"), RECORDS, ids=[r[0] for r in RECORDS])
def test_a_rig_without_a_gearbox_gets_no_fault_and_says_the_mesh_is_missing(
        name: str, channel: str, rpm: float, teeth: tuple[int, int, int]) -> None:
    """No gear meshes in this rig, so no line stands at the declared set's mesh orders: the
    diagnosis refuses to attribute, naming the missing mesh lines and the lines it did find."""
    rec = read_recording(CWRU / name, channel=channel, sample_rate_hz=12_000.0)
    zs, zp, zr = teeth
    tables = {"gearset": {"sun_teeth": zs, "planet_teeth": zp, "ring_teeth": zr,
                          "n_planets": 3, "fixed": "ring"},
              "operating": {"input_speed_rpm": rpm}}
    with pytest.raises(InsufficientDataError, match="no mesh line of the declared") as err:
        diagnose(rec, gear_context(rec, tables))
    assert "strongest lines near the mesh frequency" in err.value.reason
