"""Names, units and sign conventions of every signal in steerfeel.

This is the single vocabulary of the toolkit (see ``docs/glossary.md``).
Angles are in rad, all quantities SI.  Positive lateral quantities point to
the driver's left (ISO 8855: y to the left, yaw anticlockwise seen from above).
"""

from dataclasses import dataclass

__all__ = ["Signal", "SIGNALS", "SIGNAL_UNITS", "REQUIRED_TRIAL_COLUMNS", "REQUIRED_LANECHANGE_COLUMNS"]


@dataclass(frozen=True)
class Signal:
    """One named signal: unit and one-line meaning with sign convention."""

    name: str
    unit: str
    description: str


_TABLE = [
    ("time", "s", "time since the start of the record"),
    ("r", "m", "target path lateral position (left positive)"),
    ("T_d", "N m", "column torque disturbance, positive turning the column left"),
    ("F_y", "N", "lateral force disturbance at the centre of mass, left positive"),
    ("M_z", "N m", "yaw moment disturbance, anticlockwise positive"),
    ("T_m", "N m", "power-assistance torque on the column (zero in the trials)"),
    ("T_f", "N m", "friction torque on the column (zero in the trials)"),
    ("u", "N m", "muscle command: alpha + alpha_rd + w"),
    ("alpha", "N m", "cognitive (LQR) muscle command, the efference copy"),
    ("gamma", "rad", "the driver's estimate of the muscle length, C_theta_a xhat (reflex reference)"),
    ("alpha_rd", "N m", "stretch-reflex command after the reflex delay tau_r"),
    ("x_a1", "N m", "first activation-lag state"),
    ("T_a", "N m", "muscle activation torque (output of the activation lags)"),
    ("T_t", "N m", "tendon torque k_a (theta_a - theta_sw) acting on the handwheel"),
    ("theta_a", "rad", "muscle length referred to the column axis (spindle signal)"),
    ("theta_sw", "rad", "handwheel (steering-wheel) angle, left positive"),
    ("dtheta_sw", "rad/s", "handwheel angular velocity"),
    ("theta_c", "rad", "column (pinion) angle, left positive"),
    ("dtheta_c", "rad/s", "column angular velocity"),
    ("delta", "rad", "front-wheel steer angle theta_c / G"),
    ("v", "m/s", "lateral velocity of the centre of mass (vehicle axes)"),
    ("r_z", "rad/s", "yaw rate, anticlockwise positive"),
    ("psi", "rad", "heading (yaw) angle relative to the target path direction"),
    ("y", "m", "lateral position of the centre of mass"),
    ("e", "m", "path error y - r (opposite sign to the lane-change papers' control error)"),
    ("e_ts", "m", "previewed path error y - r + U t_s psi, the point the driver keeps on the path"),
    ("a_y", "m/s^2", "lateral acceleration of the centre of mass"),
    ("F_yf", "N", "front-axle lateral tyre force"),
    ("w", "N m", "process (neuromuscular) noise added to the muscle command"),
    ("v_e", "m", "measurement noise on the delayed path error"),
    ("v_psi", "rad", "measurement noise on the delayed heading"),
    ("v_theta_a", "rad", "measurement noise on the delayed muscle length"),
    # lane-change strand (papers 000 and 001; steerfeel.lanechange)
    ("lane", "m", "desired lateral position (centre of the desired lane), left positive"),
    ("wind", "rad", "wind disturbance added to the steering-wheel angle at the plant input"),
    ("error", "m", "control error lane - y (the lane-change papers' sign; opposite to e)"),
    ("u_p", "rad", "lane-change plant input theta_sw + wind"),
    ("h", "m/s", "lateral velocity of the lane-change plant, left positive"),
    ("remnant", "rad", "driver remnant: the part of theta_sw not explained by the driver's linear response"),
]

SIGNALS = {name: Signal(name, unit, desc) for name, unit, desc in _TABLE}
"""dict of str to :class:`Signal`: every signal name of the toolkit."""

SIGNAL_UNITS = {name: s.unit for name, s in SIGNALS.items()}
"""dict of str to str: unit of each signal."""

REQUIRED_TRIAL_COLUMNS = ("time", "r", "T_d", "theta_sw")
"""Columns every trial data file must have."""

REQUIRED_LANECHANGE_COLUMNS = ("time", "lane", "wind", "error", "theta_sw")
"""Columns every lane-change log must have (papers 000 and 001)."""
