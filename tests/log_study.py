"""The raw-log study shared by tests/model/test_logs.py and tests/identification/test_logs_fit.py.

An experiment whose ``[logs]`` table reads a simulator's own columns (ms,
degrees with the opposite sign, cm, a units row, ``;`` delimiter) and
``write_log``, which writes a record as such a log at a multiple of its rate.
``tests/`` is on ``sys.path`` through its conftest.py, so both import this module.
"""

import numpy as np

from steerfeel.logs import decimate

STUDY = """\
name = "raw log study"
dt = 0.01
[apparatus]
U = 22.0
G = 14.0
[logs]
time = { column = "t", unit = "ms" }
theta_sw = { column = "SWA", unit = "deg", sign = -1.0 }
r = { column = "PathY", unit = "cm" }
T_d = { column = "Torque", unit = "N m" }
offsets = ["theta_sw"]
delimiter = ";"
data_row = 3
[trials.1]
duration = 120.0
windows = { discard = [0.0, 20.0], identification = [20.0, 100.0], validation = [100.0, 120.0] }
[[trials.1.disturbances]]
input = "T_d"
num = [62.83185307179586]
den = [1.0, 62.83185307179586]
std = 16.0
[trials.2]
duration = 120.0
windows = { discard = [0.0, 20.0], identification = [20.0, 100.0], validation = [100.0, 120.0] }
[[trials.2.disturbances]]
input = "r"
num = [1.0, 0.0, 0.0]
den = [1.0, 1.48492424049175, 1.1025, 0.0742462120245875, 0.0025000000000000005]
std = 17.0
"""

OFFSET_DEG = 2.0


def write_log(path, rec, *, factor, offset_deg=0.0, omit=()):
    """The record as a raw log at ``factor`` times its rate: ms, degrees positive right, cm, a units row."""
    x = decimate(np.column_stack([rec.theta_sw, rec.r, rec.T_d]), factor, 1)
    cols = {
        "t": np.arange(x.shape[0]) * 1e3 * rec.dt / factor,
        "SWA": -np.degrees(x[:, 0]) + offset_deg,
        "PathY": 100.0 * x[:, 1],
        "Torque": x[:, 2],
    }
    names = [c for c in cols if c not in omit]
    with open(path, "w") as fh:
        fh.write(
            ";".join(names)
            + "\n"
            + ";".join({"t": "ms", "SWA": "deg", "PathY": "cm", "Torque": "Nm"}[c] for c in names)
            + "\n"
        )
        np.savetxt(fh, np.column_stack([cols[c] for c in names]), delimiter=";", fmt="%.12g")
    return path
