"""Parameters of the driver-steering-vehicle model, with units and provenance.

:class:`DriverParams` is a frozen dataclass holding every parameter of the
model of Niu & Cole [1]_.  Each field carries, in its metadata, the SI unit,
a one-line meaning, the source of its default and, for the eleven identified
parameters, the default search bounds and the transform used by optimisers.

The trail ``d``, the sample period ``dt`` and the disturbance settings are
properties of a trial (:class:`steerfeel.Trial`), not of the driver.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
.. [2] A. J. Pick and D. J. Cole, "A mathematical model of driver steering
   control including neuromuscular dynamics", J. Dyn. Syst. Meas. Control
   130(3), 031004, 2008.  doi:10.1115/1.2837452
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from steerfeel.errors import ParameterError
from steerfeel.files import atomic_write_text

__all__ = [
    "DriverParams",
    "PHYSICAL_RANGES",
    "IDENTIFIED",
    "FIXED",
    "PARAMETER_SETS",
    "default_bounds",
    "parameter_info",
    "load_params",
    "save_params",
]

_ISSUE = "steerfeel issue 2 suggested default"
_VEH = _ISSUE + "; mid-size passenger car as in [1]"
_NM = _ISSUE + "; typical literature range, cf. [2]"


def _p(default, unit, description, source, *, bounds=None, transform=None):
    """A dataclass field with unit, meaning, source, physical range (and bounds) as metadata."""
    meta = {"unit": unit, "description": description, "source": source}
    if bounds is not None:
        meta["bounds"] = tuple(float(b) for b in bounds)
        meta["transform"] = transform
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class DriverParams:
    """All parameters of the driver-steering-vehicle model [1]_.

    Every value is SI with angles in rad; see ``parameter_info()`` or
    ``DriverParams().table()`` for unit, meaning and source of each field.
    The first eleven fields are the identified parameters of [1]_; they
    have default search bounds (``default_bounds()``).  Noise standard
    deviations ``W``, ``V_e``, ``V_psi``, ``V_theta_a`` are per sample at the
    trial's sample period ``dt`` (spectral density std**2 * dt), so their
    meaning changes if ``dt`` is changed.
    """

    # -- identified: neuromuscular --------------------------------------
    c_a: float = _p(
        2.0, "N m s/rad", "muscle damping (Hill contractile element)", _NM, bounds=(0.1, 20.0), transform="log"
    )
    I_arm: float = _p(
        0.1, "kg m^2", "arm inertia referred to the column axis", _NM, bounds=(0.01, 0.5), transform="log"
    )
    k_r: float = _p(5.0, "N m/rad", "stretch-reflex gain", _NM, bounds=(0.0, 20.0), transform="log1p")
    # -- identified: cognitive ------------------------------------------
    W: float = _p(
        6.0,
        "N m",
        "process (neuromuscular) noise std per sample",
        _ISSUE + "; calibrated for VAF ceilings near 90 %",
        bounds=(1e-3, 50.0),
        transform="log",
    )
    V_e: float = _p(
        0.05, "m", "path-error measurement noise std per sample", _ISSUE, bounds=(1e-4, 2.0), transform="log"
    )
    V_psi: float = _p(
        0.005, "rad", "heading measurement noise std per sample", _ISSUE, bounds=(1e-5, 0.5), transform="log"
    )
    V_theta_a: float = _p(
        0.005, "rad", "muscle-length measurement noise std per sample", _ISSUE, bounds=(1e-5, 0.5), transform="log"
    )
    q_e: float = _p(
        100.0,
        "N^2",
        "LQR weight on e_ts^2 [m^2] against alpha^2 [(N m)^2]",
        _ISSUE + "; upper bound 1000 from [1] section 4.4",
        bounds=(1e-2, 1000.0),
        transform="log",
    )
    t_s: float = _p(
        0.5, "s", "time shift of the aim point: e_ts = e + U t_s psi", _ISSUE, bounds=(-1.0, 2.0), transform="linear"
    )
    # -- identified: sensory delays --------------------------------------
    tau_vi: float = _p(
        0.205,
        "s",
        "visual delay of e and psi",
        _ISSUE + " (off the dt grid on purpose)",
        bounds=(0.05, 0.5),
        transform="log",
    )
    tau_theta_a: float = _p(
        0.055,
        "s",
        "muscle-spindle delay of theta_a",
        _ISSUE + " (off the dt grid on purpose)",
        bounds=(0.02, 0.15),
        transform="log",
    )
    # -- fixed: vehicle ---------------------------------------------------
    m: float = _p(1564.0, "kg", "vehicle mass", _VEH)
    I_z: float = _p(2230.0, "kg m^2", "vehicle yaw moment of inertia", _VEH)
    a: float = _p(1.268, "m", "centre of mass to front axle", _VEH)
    b: float = _p(1.620, "m", "centre of mass to rear axle", _VEH)
    C_f: float = _p(140e3, "N/rad", "front-axle cornering stiffness (both tyres)", _VEH)
    C_r: float = _p(140e3, "N/rad", "rear-axle cornering stiffness (both tyres)", _VEH)
    U: float = _p(16.7, "m/s", "forward speed", "[1] section 3.2 (60 km/h)")
    # -- fixed: steering system -------------------------------------------
    G: float = _p(16.0, "-", "steering ratio theta_c / delta", _VEH)
    I_c: float = _p(0.02, "kg m^2", "column + roadwheel inertia referred to the column", _VEH)
    I_sw: float = _p(0.03, "kg m^2", "handwheel inertia", _VEH)
    k_t: float = _p(115.0, "N m/rad", "torsion-bar stiffness", _VEH)
    c_t: float = _p(0.1, "N m s/rad", "torsion-bar damping", _VEH)
    k_sw: float = _p(10.0, "N m/rad", "passive self-centring stiffness on the column", _VEH)
    c_sw: float = _p(0.5, "N m s/rad", "passive damping on the column", _VEH)
    # -- fixed: neuromuscular ---------------------------------------------
    tau_a1: float = _p(0.03, "s", "first muscle activation lag", _NM)
    tau_a2: float = _p(0.03, "s", "second muscle activation lag", _NM)
    k_a: float = _p(100.0, "N m/rad", "tendon stiffness (Hill series elastic element)", _NM)
    tau_r: float = _p(0.04, "s", "stretch-reflex delay (rounded to whole samples)", _NM)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"parameter '{f.name}' must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"parameter '{f.name}' must be finite, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        for name in _POSITIVE:
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"parameter '{name}' must be > 0, got {getattr(self, name)!r}")
        if self.k_r < 0.0:
            raise ParameterError(f"parameter 'k_r' must be >= 0, got {self.k_r!r}")
        for name, (lo, hi) in PHYSICAL_RANGES.items():
            value = getattr(self, name)
            if not lo <= value <= hi:
                raise ParameterError(
                    f"parameter '{name}' = {value:.6g} {_INFO[name]['unit']} is outside its "
                    f"valid range [{lo:g}, {hi:g}] ({_INFO[name]['description']})"
                )

    def replace(self, **changes) -> DriverParams:
        """Return a copy with some fields changed (unknown names are refused)."""
        unknown = sorted(set(changes) - set(_NAMES))
        if unknown:
            raise ParameterError(f"unknown parameter '{unknown[0]}' (known: {', '.join(_NAMES)})")
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """All parameters as a dict name -> value [SI]."""
        return {n: getattr(self, n) for n in _NAMES}

    def identified(self) -> dict:
        """The eleven identified parameters as a dict name -> value [SI]."""
        return {n: getattr(self, n) for n in IDENTIFIED}

    def table(self, *, names=None) -> str:
        """Plain-text table: name, value, unit, identified?, meaning."""
        names = list(_NAMES if names is None else names)
        rows = [("name", "value", "unit", "ident.", "meaning")]
        for n in names:
            info = _INFO[n]
            rows.append(
                (n, f"{getattr(self, n):.6g}", info["unit"], "yes" if n in IDENTIFIED else "", info["description"])
            )
        widths = [max(len(r[i]) for r in rows) for i in range(4)]
        lines = []
        for j, r in enumerate(rows):
            lines.append("  ".join(r[i].ljust(widths[i]) for i in range(4)) + "  " + r[4])
            if j == 0:
                lines.append("  ".join("-" * w for w in widths) + "  " + "-" * 7)
        return "\n".join(lines)

    def __str__(self):
        return self.table()


_NAMES = tuple(f.name for f in dataclasses.fields(DriverParams))
_INFO = {f.name: dict(f.metadata) for f in dataclasses.fields(DriverParams)}
IDENTIFIED = tuple(n for n in _NAMES if "bounds" in _INFO[n])
"""tuple of str: names of the eleven identified parameters, in the paper's order."""
FIXED = tuple(n for n in _NAMES if n not in IDENTIFIED)
"""tuple of str: names of the fixed (not identified) parameters."""
_POSITIVE = tuple(n for n in _NAMES if n not in ("k_r", "t_s"))

PHYSICAL_RANGES = {
    "c_a": (1e-4, 1e4),
    "I_arm": (1e-5, 10.0),
    "k_r": (0.0, 1e4),
    "W": (1e-12, 1e15),
    "V_e": (1e-12, 1e15),
    "V_psi": (1e-12, 1e15),
    "V_theta_a": (1e-12, 1e15),
    "q_e": (1e-9, 1e12),
    "t_s": (-10.0, 10.0),
    "tau_vi": (1e-4, 5.0),
    "tau_theta_a": (1e-4, 5.0),
    "m": (1.0, 1e6),
    "I_z": (0.1, 1e8),
    "a": (1e-3, 100.0),
    "b": (1e-3, 100.0),
    "C_f": (1.0, 1e9),
    "C_r": (1.0, 1e9),
    "U": (0.01, 200.0),
    "G": (0.01, 1e3),
    "I_c": (1e-6, 100.0),
    "I_sw": (1e-6, 100.0),
    "k_t": (1e-3, 1e7),
    "c_t": (1e-6, 1e6),
    "k_sw": (1e-6, 1e7),
    "c_sw": (1e-6, 1e6),
    "tau_a1": (1e-4, 10.0),
    "tau_a2": (1e-4, 10.0),
    "k_a": (1e-3, 1e7),
    "tau_r": (1e-6, 5.0),
}
"""dict of str to (float, float): the closed valid range [low, high] of every parameter [its SI unit].

Far wider than any driver, vehicle or steering system (the search bounds of
the identified parameters lie well inside; the noise stds reach 1e15 because
the SNR limits of :mod:`identification.fit.snr` push a std up to 1e12 times its
value), and narrow enough that no value inside overflows the model's
matrices: a value outside is refused before any matrix is built
(:class:`ParameterError`), never simulated.
"""
for _n in _NAMES:
    _INFO[_n]["range"] = PHYSICAL_RANGES[_n]


def parameter_info(name: str) -> dict:
    """Unit, description, source (and bounds, transform) of one parameter."""
    if name not in _INFO:
        raise ParameterError(f"unknown parameter '{name}' (known: {', '.join(_NAMES)})")
    return dict(_INFO[name])


def default_bounds(**overrides) -> dict:
    """Default search bounds of the identified parameters.

    Parameters
    ----------
    **overrides : tuple of (float, float)
        Replacement ``(lower, upper)`` bounds for some parameters.

    Returns
    -------
    dict of str to tuple
        ``name -> (lower, upper)`` in SI units for every identified parameter.
    """
    bounds = {n: _INFO[n]["bounds"] for n in IDENTIFIED}
    for name, bnd in overrides.items():
        if name not in bounds:
            raise ParameterError(f"no bounds for '{name}': it is not an identified parameter")
        lo, hi = (float(v) for v in bnd)
        if not lo < hi:
            raise ParameterError(f"bounds of '{name}' must satisfy lower < upper, got ({lo}, {hi})")
        bounds[name] = (lo, hi)
    return bounds


def save_params(params: DriverParams, path, *, name: str | None = None) -> None:
    """Write parameters to a TOML file, one ``name = value`` per line.

    Each line carries the unit and meaning as a comment.  The file is written
    atomically (temporary file, then rename).
    """
    path = Path(path)
    lines = ["# steerfeel driver parameters (SI units, angles in rad)"]
    if name:
        lines.append(f"# parameter set: {name}")
    lines.append("[params]")
    for n in _NAMES:
        info = _INFO[n]
        lines.append(f"{n} = {getattr(params, n)!r}  # [{info['unit']}] {info['description']}")
    atomic_write_text(path, "\n".join(lines) + "\n")


def load_params(path, *, base: DriverParams | None = None) -> DriverParams:
    """Read parameters from a TOML file written by :func:`save_params`.

    Keys may sit at top level or in a ``[params]`` table; missing keys take
    their values from ``base`` (default: ``DriverParams()``).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"{path}: file not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: not valid TOML ({str(exc).splitlines()[0]})") from None
    values = data.get("params", data)
    if not isinstance(values, dict):
        raise ParameterError(f"{path}: [params] must be a table")
    for key, val in values.items():
        if key not in _INFO:
            raise ParameterError(f"{path}: unknown parameter '{key}'")
        if isinstance(val, bool) or not isinstance(val, (int, float)):
            raise ParameterError(f"{path}: parameter '{key}' must be a number, got {val!r}")
    base = DriverParams() if base is None else base
    try:
        return base.replace(**values)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


PARAMETER_SETS = {
    "default": DriverParams(),
    "cocontracted": DriverParams(c_a=5.0, k_r=8.0, q_e=1000.0),
}
"""dict of str to DriverParams: named parameter sets.

``default``
    The defaults of every field (sources in the field metadata).
``cocontracted``
    A driver who tenses the arm muscles, as [1]_ (section 4.4) found in
    trial 1: larger muscle damping and reflex gain, path weight at its upper
    bound.  Illustrative values, not identified ones.
"""
