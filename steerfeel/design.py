"""The experiment as declared data: apparatus, trial design, fit roles and how logs are read.

An :class:`Experiment` holds everything about a study that is not the
driver: the fixed parameters of the apparatus (vehicle, steering system,
activation and muscle constants: any fixed field of
:class:`~steerfeel.DriverParams`), the trials by number (trail, analysis
sample period, duration, windows, the excited disturbances with their
continuous filters and per-sample stds), optional search bounds of the
identified parameters, which trials the fit uses by role, and how raw
simulator logs are read (:class:`steerfeel.logs.LogFormat`).  It is written
and read as TOML (:meth:`Experiment.to_toml`, :meth:`Experiment.from_toml`;
every key in docs/experiment.md).  The paper's experiment is
``EXPERIMENTS["niu_cole_2024"]``, the default everywhere.

Records carry their experiment: a record simulated in one has the
experiment's name, hash, TOML text and apparatus in its header
(:meth:`Experiment.header`), and :func:`resolve_experiment` applies the one
precedence rule of the toolkit: an explicit experiment must agree with
every record (apparatus, trail, dt, disturbances), else one
:class:`~steerfeel.DataError` names the file and the field; without one, the
records' own experiment is used when they all agree, ``niu_cole_2024`` for
records without one.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
.. [2] T. D. Gillespie, Fundamentals of Vehicle Dynamics, SAE, 1992,
   chapter 6 (steady-state cornering: yaw-rate gain, understeer gradient,
   critical speed).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import tomllib
import types
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from steerfeel.errors import DataError, ParameterError
from steerfeel.logs import LogFormat, read_log
from steerfeel.parameters import FIXED, IDENTIFIED, DriverParams, default_bounds, parameter_info
from steerfeel.trials import DISTURBANCE_INPUTS, RECORD_STD, TRIALS, Disturbance, Trial

__all__ = [
    "Experiment",
    "ExperimentError",
    "EXPERIMENTS",
    "DEFAULT_EXPERIMENT",
    "WINDOW_NAMES",
    "experiment",
    "experiment_from_header",
    "record_experiment",
    "read_record",
    "check_data",
    "resolve_experiment",
    "default_cutoff",
    "understeer_gradient",
    "steady_state_yaw_rate_gain",
    "critical_speed",
    "steering_modes",
    "check_params_apparatus",
]

DEFAULT_EXPERIMENT = "niu_cole_2024"
"""str: name of the experiment used where none is given (the paper's, [1]_)."""

WINDOW_NAMES = ("discard", "identification", "validation")
"""tuple of str: the analysis windows of a trial (``identification`` required)."""

_TOP_KEYS = ("name", "dt", "apparatus", "bounds", "fit", "logs", "trials")
_FIT_KEYS = ("trials", "snr_trials", "cutoff")
_TRIAL_KEYS = ("name", "trail", "dt", "duration", "windows", "disturbances")
_DIST_KEYS = ("input", "num", "den", "std")
_REL = 1e-12


class ExperimentError(ParameterError):
    """An experiment definition is invalid; ``problems`` holds one line per problem.

    The message is the first problem (and how many more there are).
    """

    def __init__(self, problems):
        self.problems = list(problems)
        first = self.problems[0]
        more = len(self.problems) - 1
        super().__init__(
            first
            + (
                f" (and {more} more problem{'s' if more > 1 else ''}: 'steerfeel experiment check' lists them)"
                if more
                else ""
            )
        )


# ----------------------------------------------------------------------------
# vehicle and steering-system quantities the apparatus implies
# ----------------------------------------------------------------------------


def understeer_gradient(params) -> float:
    """Understeer gradient ``K = m (b C_r - a C_f) / (L C_f C_r)`` [rad/(m/s^2)] of the single-track car [2]_.

    Positive: understeer; negative: oversteer.  With it the steady-state
    road-wheel angle is ``delta = L r / U + K U r``.
    """
    L = params.a + params.b
    return params.m * (params.b * params.C_r - params.a * params.C_f) / (L * params.C_f * params.C_r)


def steady_state_yaw_rate_gain(params) -> float:
    """Steady-state yaw rate per road-wheel angle ``U / (L + K U^2)`` [1/s] [2]_."""
    return params.U / (params.a + params.b + understeer_gradient(params) * params.U**2)


def critical_speed(params) -> float:
    """Speed at which an oversteering car becomes unstable, ``sqrt(-L/K)`` [m/s] (inf if it understeers)."""
    K = understeer_gradient(params)
    return math.sqrt(-(params.a + params.b) / K) if K < 0 else math.inf


def steering_modes(params) -> list:
    """The two modes of the passive steering system, hands off and the vehicle held straight.

    Handwheel inertia ``I_sw`` and column ``I_c`` coupled by the torsion bar
    (``k_t``, ``c_t``), the column on its self-centring stiffness and
    damping (``k_sw``, ``c_sw``).

    Returns
    -------
    list of tuple
        ``(natural frequency [Hz], damping ratio [-])`` per mode, lowest first.
    """
    p = params
    M = np.diag([p.I_sw, p.I_c])
    K = np.array([[p.k_t, -p.k_t], [-p.k_t, p.k_t + p.k_sw]])
    C = np.array([[p.c_t, -p.c_t], [-p.c_t, p.c_t + p.c_sw]])
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -Minv @ C]])
    lam = np.linalg.eigvals(A)
    modes = []
    for z in lam[np.imag(lam) >= 0] if np.any(np.imag(lam) > 0) else lam:
        wn = abs(z)
        modes.append((float(wn / (2 * math.pi)), float(-z.real / wn) if wn > 0 else 1.0))
    return sorted(modes)


def default_cutoff(trial: Trial) -> float:
    """The low-pass cut-off f_c [Hz] of a trial by its excited inputs ([1]_ section 4.2).

    5 Hz when the trial excites the column torque ``T_d`` (the
    neuromuscular response), otherwise 3 Hz (target path ``r``, and the
    vehicle disturbances ``F_y``, ``M_z``, which reach the driver through
    the visual loop like ``r``).
    """
    return 5.0 if "T_d" in trial.excited_inputs else 3.0


# ----------------------------------------------------------------------------
# the experiment
# ----------------------------------------------------------------------------


def _close(a, b):
    return abs(float(a) - float(b)) <= _REL * max(abs(float(a)), abs(float(b)), 1e-300)


def _fmt(v):
    return f"{float(v):.6g}"


@dataclass(frozen=True, eq=False, kw_only=True)
class Experiment:
    """A study's apparatus, trial design, fit roles and log format.

    Parameters
    ----------
    name : str
        Name of the experiment.
    trials : dict of int to Trial
        The trials by number (each ``Trial.number`` equal to its key; one
        shared ``dt``: the driver's noise stds are per sample).
    apparatus : dict of str to float, optional
        Fixed fields of :class:`~steerfeel.DriverParams` [SI]; omitted ones
        keep their defaults.  Stored complete (every fixed field).
    bounds : dict of str to (float, float), optional
        Search bounds of identified parameters overriding
        :func:`steerfeel.default_bounds`.
    fit_trials : sequence of int, optional
        Trials the fit uses (default every declared trial).
    snr_trials : sequence of int, optional
        Trials of the SNR re-identification (default: the fit trials that
        excite only ``r``, when there are at least two; else none, and the
        SNR stage is skipped with a note).
    cutoff : dict of int to float, optional
        Low-pass cut-off f_c [Hz] per trial (default :func:`default_cutoff`).
    logs : LogFormat, optional
        How raw logs are read (default: steerfeel's own record format).

    Notes
    -----
    Equality and :attr:`hash` cover every field, trial windows included.
    """

    name: str
    trials: dict
    apparatus: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)
    fit_trials: tuple = None
    snr_trials: tuple = None
    cutoff: dict = None
    logs: LogFormat = None

    def __post_init__(self):
        problems = _validate(self)
        if problems:
            raise ExperimentError(problems)

    # -- identity ---------------------------------------------------------------

    def to_dict(self) -> dict:
        """The canonical, JSON- and TOML-friendly form (every default filled in)."""
        trials = {}
        for n, t in sorted(self.trials.items()):
            trials[str(n)] = {
                "name": t.name,
                "trail": t.d,
                "duration": t.duration,
                "windows": {w: list(t.windows[w]) for w in WINDOW_NAMES if w in t.windows},
                "disturbances": [
                    {"input": d.input, "num": list(d.num), "den": list(d.den), "std": d.std} for d in t.disturbances
                ],
            }
        return {
            "name": self.name,
            "dt": self.dt,
            "apparatus": dict(self.apparatus),
            "bounds": {k: list(v) for k, v in sorted(self.bounds.items())},
            "fit": {
                "trials": list(self.fit_trials),
                "snr_trials": list(self.snr_trials),
                "cutoff": {str(n): f for n, f in sorted(self.cutoff.items())},
            },
            "logs": None if self.logs is None else self.logs.to_dict(),
            "trials": trials,
        }

    @functools.cached_property
    def hash(self) -> str:
        """SHA-256 (hex) of the canonical form: equal for equal experiments."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def short_hash(self) -> str:
        """The first 12 hex digits of :attr:`hash` (for tables and messages)."""
        return self.hash[:12]

    def __eq__(self, other):
        if not isinstance(other, Experiment):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(self.hash)

    def __repr__(self):
        return f"Experiment(name={self.name!r}, trials={sorted(self.trials)}, dt={self.dt!r}, hash={self.short_hash!r})"

    # -- access -----------------------------------------------------------------

    @property
    def dt(self) -> float:
        """The analysis sample period shared by every trial [s]."""
        return next(iter(self.trials.values())).dt

    def trial(self, n) -> Trial:
        """Trial ``n`` of the experiment.

        Raises
        ------
        ParameterError
            ``n`` is not a declared trial (one line listing the known ones).
        """
        key = n if isinstance(n, (int, np.integer)) and not isinstance(n, bool) else None
        if key is None or int(key) not in self.trials:
            raise ParameterError(
                f"experiment {self.name!r} has no trial {n!r} (trials: {', '.join(map(str, sorted(self.trials)))})"
            )
        return self.trials[int(key)]

    def params(self, **identified) -> DriverParams:
        """A :class:`~steerfeel.DriverParams` with this apparatus (identified values from ``identified``).

        Raises
        ------
        ParameterError
            A name that is not an identified parameter (the apparatus is the
            experiment's), or a value out of its range.
        """
        fixed = sorted(set(identified) & set(FIXED))
        if fixed:
            raise ParameterError(
                f"'{fixed[0]}' is part of the apparatus of experiment {self.name!r} "
                f"({_fmt(self.apparatus[fixed[0]])}), not an identified parameter"
            )
        return DriverParams(**self.apparatus).replace(**identified)

    def search_bounds(self, **overrides) -> dict:
        """Search bounds: ``overrides`` over the experiment's over :func:`steerfeel.default_bounds`."""
        return default_bounds(**{**self.bounds, **overrides})

    # -- TOML ---------------------------------------------------------------------

    def to_toml(self, path=None) -> str:
        """The experiment as TOML (the form of docs/experiment.md); also written to ``path`` if given.

        Every apparatus field is written with its unit and meaning, the
        default bounds as comments: the output is a template to edit.
        """
        lines = [
            "# steerfeel experiment: every key is described in docs/experiment.md (SI units, angles in rad)",
            f"name = {_toml_str(self.name)}",
            f"dt = {self.dt!r}                 # analysis sample period [s], shared by every trial",
            "",
            "[apparatus]               # fixed DriverParams fields [SI]; omitted ones keep their defaults",
        ]
        for n in FIXED:
            info = parameter_info(n)
            lines.append(f"{n} = {self.apparatus[n]!r}".ljust(26) + f"# [{info['unit']}] {info['description']}")
        lines += [
            "",
            "[bounds]                  # identified-parameter search bounds [low, high]; omitted ones keep "
            "steerfeel.default_bounds()",
        ]
        defaults = default_bounds()
        for n in IDENTIFIED:
            if n in self.bounds:
                lo, hi = self.bounds[n]
                lines.append(f"{n} = [{lo!r}, {hi!r}]")
            else:
                lo, hi = defaults[n]
                lines.append(f"# {n} = [{lo!r}, {hi!r}]".ljust(34) + f"# [{parameter_info(n)['unit']}] default")
        cut = ", ".join(f"{n} = {f!r}" for n, f in sorted(self.cutoff.items()))
        lines += [
            "",
            "[fit]                     # which trials the fit uses, by role",
            f"trials = {_toml_list(self.fit_trials)}",
            f"snr_trials = {_toml_list(self.snr_trials)}"
            + ("  # none: the SNR stage is skipped" if not self.snr_trials else ""),
            f"cutoff = {{ {cut} }}     # low-pass f_c [Hz] per trial",
            "",
        ]
        if self.logs is None:
            lines += [
                "# [logs]                  # how raw logs are read (default: steerfeel's own record format)",
                '# time = { column = "Time", unit = "s" }',
                '# theta_sw = { column = "SWA", unit = "deg" }',
                '# r = { column = "TargetY", unit = "m" }',
                '# T_d = { column = "DistTorque", unit = "N m" }',
                '# offsets = ["theta_sw"]',
                "",
            ]
        else:
            lines.append("[logs]                    # how raw logs are read")
            d = self.logs.to_dict()
            for key in ("time", "theta_sw", "r", "T_d", "F_y", "M_z"):
                if key in d:
                    lines.append(f"{key} = {_toml_inline(d[key])}")
            lines.append(f"offsets = {_toml_list(d['offsets'])}")
            lines.append(f"delimiter = {_toml_str(d['delimiter'])}")
            lines.append(f"header_row = {d['header_row']}")
            lines.append(f"data_row = {d['data_row']}")
            lines.append("")
        for n, t in sorted(self.trials.items()):
            lines += [
                f"[trials.{n}]",
                f"name = {_toml_str(t.name)}",
                f"trail = {t.d!r}".ljust(26) + "# d [m]",
                f"duration = {t.duration!r}".ljust(26) + "# [s]",
                "windows = { "
                + ", ".join(f"{w} = [{t.windows[w][0]!r}, {t.windows[w][1]!r}]" for w in WINDOW_NAMES if w in t.windows)
                + " }",
            ]
            for d in t.disturbances:
                lines += [
                    "",
                    f"[[trials.{n}.disturbances]]",
                    f"input = {_toml_str(d.input)}",
                    f"num = {_toml_list(d.num)}",
                    f"den = {_toml_list(d.den)}",
                    f"std = {_toml_str(d.std) if d.from_record else repr(d.std)}".ljust(26)
                    + "# per-sample white-noise std [unit of the input]",
                ]
            lines.append("")
        text = "\n".join(lines).rstrip("\n") + "\n"
        if path is not None:
            from steerfeel.files import atomic_write_text

            atomic_write_text(path, text)
        return text

    @classmethod
    def from_toml(cls, source) -> Experiment:
        """Read an experiment from a TOML file, or from TOML text.

        Parameters
        ----------
        source : str or os.PathLike
            A path (``os.PathLike``, or a ``str`` without a newline), or the
            TOML text itself (a ``str`` holding a newline).

        Raises
        ------
        ExperimentError
            The file cannot be read, is not TOML, has an unknown key, or a
            value out of its range; the message names the file and the key
            (``problems`` holds every problem found).
        """
        if isinstance(source, str) and "\n" in source:
            text, where = source, "<experiment>"
        else:
            where = os.fspath(source)
            try:
                text = Path(where).read_text(encoding="utf-8")
            except FileNotFoundError:
                raise ExperimentError([f"{where}: experiment file not found"]) from None
            except UnicodeDecodeError:
                raise ExperimentError([f"{where}: not a UTF-8 text file"]) from None
            except OSError as exc:
                raise ExperimentError([f"{where}: cannot read ({exc.strerror or type(exc).__name__})"]) from None
        return cls.from_text(text, source=where)

    @classmethod
    def from_text(cls, text: str, *, source: str = "<experiment>") -> Experiment:
        """Read an experiment from TOML text; ``source`` names it in messages."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ExperimentError([f"{source}: not valid TOML ({str(exc).splitlines()[0]})"]) from None
        return _from_mapping(data, source)

    def check_trial(self, trial: Trial) -> Trial:
        """Refuse a trial whose design differs from this experiment's trial of the same number.

        The trail, the sample period and the disturbances (inputs, filters,
        stds) must be equal; the duration may be shorter.  Returns the
        declared trial.

        Raises
        ------
        ParameterError
            One line naming the trial and the field.
        """
        t = self.trial(trial.number)
        where = f"trial {trial.number}"
        if not _close(trial.d, t.d):
            raise ParameterError(
                f"{where}: trail d = {_fmt(trial.d)} m, but experiment {self.name!r} has d = {_fmt(t.d)} m"
            )
        if not _close(trial.dt, t.dt):
            raise ParameterError(
                f"{where}: dt = {_fmt(trial.dt)} s, but experiment {self.name!r} has dt = {_fmt(t.dt)} s"
            )
        if trial.disturbances != t.disturbances:
            raise ParameterError(
                f"{where}: its disturbances differ from trial {t.number} of experiment "
                f"{self.name!r} (inputs, filters or stds)"
            )
        return t

    # -- records ------------------------------------------------------------------

    def header(self) -> dict:
        """Metadata a record simulated or read in this experiment carries (``metadata["experiment"]``)."""
        return {"name": self.name, "hash": self.hash, "toml": self.to_toml()}

    def check_record(self, record) -> Trial:
        """Check one record against this experiment; return its declared trial.

        The record's trial must be declared; its sample period must be the
        experiment's ``dt``; the trail ``d``, the apparatus and the
        disturbances its header states (where it states them) must equal
        the experiment's; the inputs the trial excites must be recorded.

        Raises
        ------
        DataError
            One line naming the file and the field that disagrees.
        """
        meta = record.metadata
        src = meta.get("file") or f"driver {meta.get('driver')} trial {meta.get('trial')}"
        n = meta.get("trial")
        if n is None:
            raise DataError(f"{src}: the record has no trial number")
        if int(n) not in self.trials:
            raise DataError(
                f"{src}: trial {n} is not a trial of experiment {self.name!r} (trials: "
                f"{', '.join(map(str, sorted(self.trials)))})"
            )
        t = self.trials[int(n)]
        if record.dt is None or not abs(float(record.dt) - t.dt) <= 1e-6 * t.dt:
            raise DataError(
                f"{src}: dt = {_fmt(record.dt)} s, but experiment {self.name!r} analyses at dt = "
                f"{_fmt(t.dt)} s (raw logs are brought to dt by [logs]; resample the record)"
            )
        if meta.get("d") is not None and not _close(meta["d"], t.d):
            raise DataError(
                f"{src}: header says trail d = {_fmt(meta['d'])} m, but trial {n} of experiment "
                f"{self.name!r} has d = {_fmt(t.d)} m"
            )
        app = meta.get("apparatus")
        if isinstance(app, dict):
            for key, value in app.items():
                if key in self.apparatus and isinstance(value, (int, float)) and not _close(value, self.apparatus[key]):
                    unit = parameter_info(key)["unit"]
                    raise DataError(
                        f"{src}: header apparatus {key} = {_fmt(value)} {unit}, but experiment "
                        f"{self.name!r} has {key} = {_fmt(self.apparatus[key])} {unit}"
                    )
        dists = meta.get("disturbances")
        if isinstance(dists, list):
            stated = {d.get("input"): d for d in dists if isinstance(d, dict)}
            if set(stated) != set(t.excited_inputs):
                raise DataError(
                    f"{src}: header disturbances excite {', '.join(sorted(map(str, stated))) or 'none'}, "
                    f"but trial {n} of experiment {self.name!r} excites {', '.join(t.excited_inputs)}"
                )
            for d in t.disturbances:
                s = stated[d.input]
                for key in ("num", "den"):
                    got = s.get(key)
                    if not (
                        isinstance(got, list)
                        and len(got) == len(getattr(d, key))
                        and all(_close(a, b) for a, b in zip(got, getattr(d, key)))
                    ):
                        raise DataError(
                            f"{src}: header disturbance {d.input} filter {key} = {got!r}, but trial {n} "
                            f"of experiment {self.name!r} has {list(getattr(d, key))!r}"
                        )
                if not d.from_record and isinstance(s.get("std"), (int, float)) and not _close(s["std"], d.std):
                    raise DataError(
                        f"{src}: header disturbance {d.input} std = {_fmt(s['std'])}, but trial {n} of "
                        f"experiment {self.name!r} has std = {_fmt(d.std)}"
                    )
        for inp in t.excited_inputs:
            if inp not in record:
                raise DataError(f"{src}: column {inp!r} missing: trial {n} of experiment {self.name!r} excites it")
        return t

    def prepare(self, record):
        """Check a record (:meth:`check_record`) and give it this experiment's header.

        Returns a record (arrays shared) whose metadata hold this
        experiment's :meth:`header`, its trail, and the trial's windows
        where the record states none.
        """
        t = self.check_record(record)
        meta = dict(record.metadata)
        meta["experiment"] = self.header()
        meta["d"] = t.d
        meta["apparatus"] = dict(self.apparatus)
        if not meta.get("windows"):
            end = max(span[1] for span in t.windows.values())
            if record.duration < end - 0.5 * t.dt:
                src = meta.get("file") or "<record>"
                raise DataError(
                    f"{src}: record too short for the windows of trial {t.number} of experiment "
                    f"{self.name!r}: {end:g} s needed, found {record.duration:g} s"
                )
            meta["windows"] = {w: list(span) for w, span in t.windows.items()}
        return type(record)(record.time, dict(record.signals), meta)

    def trial_for_record(self, record) -> Trial:
        """The trial of a record: declared trial, the record's length, ``std = "record"`` estimated.

        A disturbance declared with ``std = "record"`` gets the std that
        reproduces the recorded disturbance's RMS over the record's
        identification window: ``RMS / unit_rms`` (:meth:`Disturbance.unit_rms`).
        """
        t = self.check_record(record)
        t = t.replace(dt=float(record.dt), duration=float(record.n_samples * record.dt))
        stds = self.record_stds(record)
        return t.with_stds(stds) if stds else t

    def record_stds(self, record) -> dict:
        """Per-sample stds estimated from a record for its trial's ``std = "record"`` disturbances.

        Returns
        -------
        dict of str to float
            Input -> std [unit of the input] (empty when every std is declared).
        """
        t = self.check_record(record)
        out = {}
        windows = record.metadata.get("windows") or {w: list(s) for w, s in t.windows.items()}
        if "identification" not in windows:
            src = record.metadata.get("file") or "<record>"
            raise DataError(f"{src}: no identification window (needed to estimate std = 'record')")
        start, end = windows["identification"]
        k = (record.time - record.time[0] >= start - 1e-6 * t.dt) & (record.time - record.time[0] < end - 1e-6 * t.dt)
        for d in t.disturbances:
            if d.from_record:
                x = np.asarray(record[d.input], float)[k]
                rms = float(np.sqrt(np.mean(x**2)))
                if not rms > 0:
                    src = record.metadata.get("file") or "<record>"
                    raise DataError(
                        f"{src}: column {d.input!r} is zero over the identification window: its "
                        f"std = 'record' cannot be estimated"
                    )
                out[d.input] = rms / d.unit_rms(t.dt)
        return out

    def read_log(self, path, *, driver: str, trial: int, sampling=None):
        """Read a raw simulator log of one driver and trial through :attr:`logs`.

        Returns
        -------
        TrialData
            On the grid ``k dt``, SI units, with this experiment's header,
            the trial's windows and trail, ``log`` (what was done: the log's
            sample period and jitter, the resampling ratio, the offsets
            removed [SI]) and ``offsets`` in its metadata.

        Raises
        ------
        DataError
            The experiment has no ``[logs]`` table, or the log is unusable
            (one line naming the file and column).
        """
        from steerfeel.io import TrialData

        src = os.fspath(path)
        if self.logs is None:
            raise DataError(f"{src}: experiment {self.name!r} has no [logs] table, so raw logs cannot be read")
        try:
            t = self.trial(trial)
        except ParameterError as exc:
            raise DataError(f"{src}: {exc}") from None
        time, signals, report = read_log(
            path,
            self.logs,
            dt=t.dt,
            duration=t.duration,
            excited=t.excited_inputs,
            windows=t.windows,
            sampling=sampling,
        )
        meta = {
            "trial": t.number,
            "driver": str(driver),
            "dt": t.dt,
            "duration": float(time.size * t.dt),
            "windows": {w: list(s) for w, s in t.windows.items()},
            "d": t.d,
            "source": "raw log",
            "log": report.to_dict(),
            "offsets": dict(report.offsets),
            "apparatus": dict(self.apparatus),
            "experiment": self.header(),
            "file": src,
        }
        return TrialData.from_arrays(time, metadata=meta, **signals)

    # -- what it implies ------------------------------------------------------------

    def implications(self) -> dict:
        """What the experiment implies, for ``steerfeel experiment check``.

        Returns
        -------
        dict
            ``yaw_rate_gain`` [1/s] (per road-wheel angle) and
            ``yaw_rate_gain_handwheel`` [1/s] (per handwheel angle),
            ``understeer_gradient`` [rad/(m/s^2)], ``critical_speed`` or
            ``characteristic_speed`` [m/s], ``steering_modes`` ``[(f [Hz],
            zeta [-])]``; per trial ``disturbances`` (``input``, ``design_rms``
            [unit] or None for ``std = "record"``, ``band`` [Hz]) and the
            default driver's ``stable``, ``spectral_radius``, ``reason``.
        """
        from steerfeel.driver import DriverModel

        p = self.params()
        K = understeer_gradient(p)
        L = p.a + p.b
        out = {
            "yaw_rate_gain": steady_state_yaw_rate_gain(p),
            "yaw_rate_gain_handwheel": steady_state_yaw_rate_gain(p) / p.G,
            "understeer_gradient": K,
            "steering_modes": steering_modes(p),
            "trials": {},
        }
        if K > 0:
            out["characteristic_speed"] = math.sqrt(L / K)
        elif K < 0:
            out["critical_speed"] = critical_speed(p)
        for n, t in sorted(self.trials.items()):
            dists = [
                {
                    "input": d.input,
                    "design_rms": None if d.from_record else float(d.std * d.unit_rms(t.dt)),
                    "std": d.std,
                    "band": d.bandwidth(),
                }
                for d in t.disturbances
            ]
            entry = {
                "disturbances": dists,
                "cutoff": self.cutoff[n],
                "fit": n in self.fit_trials,
                "snr": n in self.snr_trials,
            }
            if any(d.from_record for d in t.disturbances):
                # the internal model needs a number: the check uses the design std 1 per sample
                t = t.with_stds({d.input: 1.0 for d in t.disturbances if d.from_record})
                entry["note"] = "stability checked with std = 1 for the 'record' disturbances"
            m = DriverModel(p, t)
            entry.update(stable=bool(m.is_stable), spectral_radius=float(m.spectral_radius), reason=m.reason)
            out["trials"][n] = entry
        return out


# ----------------------------------------------------------------------------
# validation (collects every problem)
# ----------------------------------------------------------------------------


def _validate(e) -> list:
    """Normalise the fields of an Experiment in place; return the list of problems."""
    problems = []
    if not isinstance(e.name, str) or not e.name.strip():
        problems.append(f"name: expected a non-empty string, got {e.name!r}")
    # apparatus
    app = {}
    if not isinstance(e.apparatus, dict):
        problems.append("apparatus: expected a table of fixed parameters")
        raw = {}
    else:
        raw = dict(e.apparatus)
    base = DriverParams()
    apparatus_ok = True
    for key, value in raw.items():
        if key in IDENTIFIED:
            problems.append(
                f"[apparatus] {key}: is an identified parameter, not part of the apparatus "
                f"(set its search range in [bounds])"
            )
            apparatus_ok = False
        elif key not in FIXED:
            problems.append(f"[apparatus]: unknown key {key!r} (known: {', '.join(FIXED)})")
            apparatus_ok = False
        elif (
            isinstance(value, bool)
            or not isinstance(value, (int, float, np.integer, np.floating))
            or not math.isfinite(value)
        ):
            problems.append(
                f"[apparatus] {key}: expected a finite number [{parameter_info(key)['unit']}], got {value!r}"
            )
            apparatus_ok = False
        elif value <= 0:
            problems.append(
                f"[apparatus] {key} = {value!r} {parameter_info(key)['unit']}: must be > 0 "
                f"({parameter_info(key)['description']})"
            )
            apparatus_ok = False
        else:
            app[key] = float(value)
    full = {n: app.get(n, getattr(base, n)) for n in FIXED}
    object.__setattr__(e, "apparatus", full)
    params = None
    if apparatus_ok:
        params = DriverParams(**full)
        Ucrit = critical_speed(params)
        if params.U >= Ucrit:
            problems.append(
                f"[apparatus]: the car oversteers (understeer gradient "
                f"{understeer_gradient(params):.4g} rad/(m/s^2)) and U = {_fmt(params.U)} m/s is beyond "
                f"its critical speed {_fmt(Ucrit)} m/s: the vehicle alone is unstable"
            )
    # trials
    trials = {}
    if not isinstance(e.trials, dict) or not e.trials:
        problems.append("trials: at least one trial is needed ([trials.1] ...)")
    else:
        for key, t in e.trials.items():
            if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or key < 1:
                problems.append(f"[trials.{key}]: trial numbers must be positive integers")
                continue
            if not isinstance(t, Trial):
                problems.append(f"[trials.{key}]: expected a Trial, got {type(t).__name__}")
                continue
            if t.number != int(key):
                problems.append(f"[trials.{key}]: holds trial number {t.number}")
                continue
            trials[int(key)] = t
    object.__setattr__(e, "trials", dict(sorted(trials.items())))
    dts = sorted({t.dt for t in trials.values()})
    if len(dts) > 1:
        problems.append(
            f"trials: every trial must share one dt (the driver's noise stds are per sample), got "
            f"{', '.join(map(_fmt, dts))} s"
        )
    for n, t in trials.items():
        if not t.disturbances:
            problems.append(f"[trials.{n}]: excites no input (declare at least one [[trials.{n}.disturbances]])")
        inputs = t.excited_inputs
        dup = sorted({i for i in inputs if inputs.count(i) > 1})
        if dup:
            problems.append(f"[trials.{n}]: input {dup[0]!r} has two disturbances")
        if "identification" not in t.windows:
            problems.append(f"[trials.{n}] windows: no identification window")
        for w in t.windows:
            if w not in WINDOW_NAMES:
                problems.append(f"[trials.{n}] windows: unknown window {w!r} (known: {', '.join(WINDOW_NAMES)})")
        if not math.isfinite(t.d) or t.d < 0:
            problems.append(f"[trials.{n}] trail = {t.d!r} m: must be a finite number >= 0")
    # bounds
    bounds = {}
    if not isinstance(e.bounds, dict):
        problems.append("bounds: expected a table of [low, high] per identified parameter")
    else:
        for key, bnd in e.bounds.items():
            if key not in IDENTIFIED:
                problems.append(f"[bounds]: {key!r} is not an identified parameter (known: {', '.join(IDENTIFIED)})")
                continue
            try:
                lo, hi = (float(v) for v in bnd)
                if isinstance(bnd, str) or not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                    raise ValueError
            except (TypeError, ValueError):
                problems.append(f"[bounds] {key}: expected [low, high] with finite low < high, got {bnd!r}")
                continue
            try:
                base.replace(**{key: lo})
                base.replace(**{key: hi})
            except ParameterError as exc:
                problems.append(f"[bounds] {key}: {exc}")
                continue
            bounds[key] = (lo, hi)
    object.__setattr__(e, "bounds", bounds)
    if dts and len(dts) == 1:
        dt = dts[0]
        eff = default_bounds(**bounds)
        for name in ("tau_vi", "tau_theta_a"):
            lo, hi = eff[name]
            if hi < 2 * dt:
                problems.append(
                    f"[bounds] {name} = [{_fmt(lo)}, {_fmt(hi)}] s lies below 2 dt = {_fmt(2 * dt)} s, "
                    f"the shortest delay the model represents: widen it or lower dt"
                )
    # fit roles
    declared = tuple(trials)
    fit_trials = declared if e.fit_trials is None else _trial_list(e.fit_trials, "[fit] trials", declared, problems)
    if e.fit_trials is not None and not fit_trials and not any("[fit] trials" in p for p in problems):
        problems.append("[fit] trials: at least one trial is needed")
    object.__setattr__(e, "fit_trials", tuple(fit_trials))
    if e.snr_trials is None:
        r_only = tuple(n for n in fit_trials if n in trials and trials[n].excited_inputs == ("r",))
        snr = r_only if len(r_only) >= 2 else ()
    else:
        snr = _trial_list(e.snr_trials, "[fit] snr_trials", declared, problems)
        for n in snr:
            if n not in fit_trials:
                problems.append(
                    f"[fit] snr_trials: trial {n} is not among the fit trials ({', '.join(map(str, fit_trials))})"
                )
    object.__setattr__(e, "snr_trials", tuple(snr))
    cutoff = {}
    given = {} if e.cutoff is None else e.cutoff
    if not isinstance(given, dict):
        problems.append("[fit] cutoff: expected a table of trial number = f_c [Hz]")
        given = {}
    for key, f in given.items():
        try:
            n = int(key)
            if isinstance(key, bool) or str(n) != str(key).strip():
                raise ValueError
        except (TypeError, ValueError):
            problems.append(f"[fit] cutoff: key {key!r} is not a trial number")
            continue
        if n not in trials:
            problems.append(f"[fit] cutoff: trial {n} is not declared")
            continue
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or f <= 0:
            problems.append(f"[fit] cutoff {n}: expected a positive number of Hz, got {f!r}")
            continue
        cutoff[n] = float(f)
    for n, t in trials.items():
        if n not in cutoff and t.disturbances:
            cutoff[n] = default_cutoff(t)
        if n in cutoff and not cutoff[n] < 0.5 / t.dt:
            problems.append(
                f"[fit] cutoff {n} = {_fmt(cutoff[n])} Hz is not below the Nyquist frequency "
                f"{_fmt(0.5 / t.dt)} Hz of dt = {_fmt(t.dt)} s"
            )
    object.__setattr__(e, "cutoff", dict(sorted(cutoff.items())))
    # logs
    if e.logs is not None:
        if not isinstance(e.logs, LogFormat):
            problems.append(f"logs: expected a LogFormat, got {type(e.logs).__name__}")
        else:
            for n, t in trials.items():
                for inp in t.excited_inputs:
                    if inp not in e.logs.channels:
                        problems.append(
                            f"[logs]: trial {n} excites {inp!r} but no column is mapped to it "
                            f"(add {inp} = {{ column = ..., unit = ... }})"
                        )
                if e.logs.offsets and "discard" not in t.windows:
                    problems.append(f"[logs] offsets: trial {n} has no discard window to measure them over")
    return problems


def _trial_list(values, where, declared, problems):
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        problems.append(f"{where}: expected a list of trial numbers, got {values!r}")
        return ()
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            problems.append(f"{where}: {v!r} is not a trial number")
            continue
        if int(v) not in declared:
            problems.append(f"{where}: trial {v} is not declared (trials: {', '.join(map(str, declared))})")
            continue
        if int(v) in out:
            problems.append(f"{where}: trial {v} is given twice")
            continue
        out.append(int(v))
    return tuple(out)


# ----------------------------------------------------------------------------
# TOML reading and writing
# ----------------------------------------------------------------------------


def _toml_str(s) -> str:
    return json.dumps(str(s), ensure_ascii=False)


def _toml_list(values) -> str:
    return "[" + ", ".join(repr(v) if not isinstance(v, str) else _toml_str(v) for v in values) + "]"


def _toml_inline(d: dict) -> str:
    parts = []
    for k, v in d.items():
        parts.append(f"{k} = {_toml_str(v) if isinstance(v, str) else repr(v)}")
    return "{ " + ", ".join(parts) + " }"


def _number(value, where, problems, *, positive=False, allow_zero=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        problems.append(f"{where}: expected a finite number, got {value!r}")
        return None
    if positive and not (value > 0 or (allow_zero and value == 0)):
        problems.append(f"{where}: must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
        return None
    return float(value)


def _unknown(table, known, where, problems):
    for key in table:
        if key not in known:
            problems.append(f"{where}: unknown key {key!r} (known: {', '.join(known)})")


def _from_mapping(data, source) -> Experiment:
    problems = []

    def at(p):
        return f"{source}: {p}"

    _unknown(data, _TOP_KEYS, at("top level"), problems)
    name = data.get("name")
    if name is None:
        problems.append(at('name: missing (name = "my study")'))
        name = "?"
    elif not isinstance(name, str) or not name.strip():
        problems.append(at(f"name: expected a non-empty string, got {name!r}"))
        name = "?"
    top_dt = data.get("dt")
    if top_dt is not None:
        top_dt = _number(top_dt, at("dt"), problems, positive=True)
    for key in ("apparatus", "bounds", "fit", "logs", "trials"):
        if key in data and not isinstance(data[key], dict):
            problems.append(at(f"[{key}] must be a table"))
    apparatus = data.get("apparatus", {}) if isinstance(data.get("apparatus", {}), dict) else {}
    bounds = data.get("bounds", {}) if isinstance(data.get("bounds", {}), dict) else {}
    fit = data.get("fit", {}) if isinstance(data.get("fit", {}), dict) else {}
    _unknown(fit, _FIT_KEYS, at("[fit]"), problems)
    logs = None
    if isinstance(data.get("logs"), dict):
        try:
            logs = LogFormat.from_dict(data["logs"])
        except ParameterError as exc:
            problems.append(at(str(exc)))
    trials = {}
    raw_trials = data.get("trials", {}) if isinstance(data.get("trials", {}), dict) else {}
    if not raw_trials:
        problems.append(at("no trials declared ([trials.1] ...)"))
    for key, spec in raw_trials.items():
        where = f"[trials.{key}]"
        try:
            n = int(key)
            if n < 1 or str(n) != key:
                raise ValueError
        except ValueError:
            problems.append(at(f"{where}: trial numbers must be positive integers"))
            continue
        if not isinstance(spec, dict):
            problems.append(at(f"{where} must be a table"))
            continue
        _unknown(spec, _TRIAL_KEYS, at(where), problems)
        before = len(problems)
        tname = spec.get("name", f"trial {n}")
        if not isinstance(tname, str):
            problems.append(at(f"{where} name: expected a string, got {tname!r}"))
        d = _number(spec.get("trail", 0.0), at(f"{where} trail"), problems, positive=True, allow_zero=True)
        dt = spec.get("dt", top_dt)
        if dt is None:
            problems.append(at(f"{where}: no dt (give dt at the top level or in the trial)"))
        else:
            dt = _number(dt, at(f"{where} dt"), problems, positive=True)
        if "duration" not in spec:
            problems.append(at(f"{where}: no duration [s]"))
            duration = None
        else:
            duration = _number(spec["duration"], at(f"{where} duration"), problems, positive=True)
        if duration is not None and dt is not None and duration < 10 * dt:
            problems.append(at(f"{where} duration = {duration!r} s: shorter than 10 samples"))
        windows = {}
        wspec = spec.get("windows")
        if not isinstance(wspec, dict):
            problems.append(at(f"{where}: no windows table (windows = {{ identification = [start, end], ... }})"))
        else:
            for w, span in wspec.items():
                if w not in WINDOW_NAMES:
                    problems.append(at(f"{where} windows: unknown window {w!r} (known: {', '.join(WINDOW_NAMES)})"))
                    continue
                ok = (
                    isinstance(span, list)
                    and len(span) == 2
                    and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in span)
                    and 0 <= span[0] < span[1]
                )
                if not ok:
                    problems.append(
                        at(f"{where} windows {w}: expected [start, end] in s with 0 <= start < end, got {span!r}")
                    )
                    continue
                if duration is not None and span[1] > duration + 1e-9:
                    problems.append(
                        at(f"{where} windows {w}: ends at {span[1]!r} s, after the duration {duration!r} s")
                    )
                    continue
                windows[w] = (float(span[0]), float(span[1]))
            if "identification" not in wspec:
                problems.append(at(f"{where} windows: no identification window"))
        dists = []
        dspec = spec.get("disturbances", [])
        if not isinstance(dspec, list) or not dspec:
            problems.append(at(f"{where}: excites no input (declare at least one [[trials.{n}.disturbances]])"))
            dspec = []
        for i, ds in enumerate(dspec, start=1):
            dwhere = f"[[trials.{n}.disturbances]] {i}"
            if not isinstance(ds, dict):
                problems.append(at(f"{dwhere} must be a table"))
                continue
            _unknown(ds, _DIST_KEYS, at(dwhere), problems)
            missing = [k for k in _DIST_KEYS if k not in ds]
            if missing:
                problems.append(at(f"{dwhere}: missing {', '.join(missing)}"))
                continue
            std = ds["std"]
            if isinstance(std, str) and std != RECORD_STD:
                problems.append(at(f'{dwhere} std: expected a number or "record", got {std!r}'))
                continue
            inp = ds["input"]
            if inp not in DISTURBANCE_INPUTS:
                problems.append(at(f"{dwhere} input: {inp!r} is not one of {', '.join(DISTURBANCE_INPUTS)}"))
                continue
            try:
                dists.append(
                    Disturbance(
                        inp,
                        std,
                        tuple(ds["num"]) if isinstance(ds["num"], list) else ds["num"],
                        tuple(ds["den"]) if isinstance(ds["den"], list) else ds["den"],
                    )
                )
            except ParameterError as exc:
                problems.append(at(f"{dwhere}: {exc}"))
        if len(problems) > before:
            continue
        try:
            trials[n] = Trial(n, tname, d, tuple(dists), dt=dt, duration=duration, windows=windows)
        except ParameterError as exc:
            problems.append(at(f"{where}: {exc}"))
    fields = dict(
        name=name,
        trials=trials,
        apparatus=apparatus,
        bounds=bounds,
        fit_trials=fit.get("trials"),
        snr_trials=fit.get("snr_trials"),
        cutoff=fit.get("cutoff"),
        logs=logs,
    )
    # the experiment-level checks run on what parsed, so that every problem is reported at once
    parsed_all = len(trials) == len(raw_trials) and bool(raw_trials)
    for p in _validate(types.SimpleNamespace(**fields)):
        if parsed_all or not p.startswith(("trials:", "[fit]")):
            problems.append(at(p))
    if problems:
        raise ExperimentError(problems)
    return Experiment(**fields)


# ----------------------------------------------------------------------------
# the paper's experiment, lookup, records
# ----------------------------------------------------------------------------


def _paper_experiment() -> Experiment:
    base = DriverParams()
    return Experiment(
        name=DEFAULT_EXPERIMENT,
        trials=dict(TRIALS),
        apparatus={n: getattr(base, n) for n in FIXED},
        fit_trials=(1, 2, 3),
        snr_trials=(2, 3),
    )


EXPERIMENTS = {DEFAULT_EXPERIMENT: _paper_experiment()}
"""dict of str to Experiment: named experiments.

``niu_cole_2024``
    The experiment of [1]_: the default apparatus of
    :class:`~steerfeel.DriverParams` (a mid-size car at 60 km/h), trials 1-3
    of their Table 1 and the trial-3 variants 4 and 5 (``steerfeel.TRIALS``);
    the fit uses trials 1-3, the SNR re-identification trials 2 and 3,
    f_c 5 Hz in trial 1 and 3 Hz in the others.
"""


def experiment(name_or_path) -> Experiment:
    """A named experiment (:data:`EXPERIMENTS`) or one read from a TOML file.

    Parameters
    ----------
    name_or_path : str, os.PathLike or Experiment
        A key of :data:`EXPERIMENTS`, a path to a ``.toml`` file, or an
        Experiment (returned as is).
    """
    if isinstance(name_or_path, Experiment):
        return name_or_path
    if isinstance(name_or_path, str) and name_or_path in EXPERIMENTS:
        return EXPERIMENTS[name_or_path]
    path = os.fspath(name_or_path)
    if not path.lower().endswith(".toml") and not os.path.exists(path):
        raise ParameterError(
            f"--experiment: unknown experiment {path!r} (known: {', '.join(EXPERIMENTS)}; or a FILE.toml)"
        )
    return Experiment.from_toml(Path(path))


_as_experiment = experiment


@functools.lru_cache(maxsize=32)
def _from_header_text(text: str, source: str) -> Experiment:
    return Experiment.from_text(text, source=source)


def experiment_from_header(head, *, source="<record>"):
    """The experiment of a header's ``experiment`` entry (:meth:`Experiment.header`), or None for None.

    Rebuilt from its TOML text, or a known experiment by name; the hash is
    checked.

    Raises
    ------
    DataError
        The entry cannot be rebuilt, or its text does not match its hash.
    """
    if head is None:
        return None
    if not isinstance(head, dict):
        raise DataError(f"{source}: header 'experiment' must be an object with name, hash and toml")
    text, name, digest = head.get("toml"), head.get("name"), head.get("hash")
    if isinstance(text, str):
        try:
            exp = _from_header_text(text, f"{source} (header experiment)")
        except ParameterError as exc:
            raise DataError(str(exc).splitlines()[0]) from None
    elif isinstance(name, str) and name in EXPERIMENTS:
        exp = EXPERIMENTS[name]
    else:
        raise DataError(f"{source}: header experiment {name!r} is not a known experiment and carries no TOML text")
    if digest is not None and digest != exp.hash:
        raise DataError(
            f"{source}: header experiment {exp.name!r}: hash {str(digest)[:12]} does not match its "
            f"definition ({exp.short_hash}); the header was edited"
        )
    return exp


def record_experiment(record):
    """The experiment a record's header carries, or None (see :func:`experiment_from_header`)."""
    return experiment_from_header(record.metadata.get("experiment"), source=record.metadata.get("file") or "<record>")


def resolve_experiment(records, *, experiment=None) -> Experiment:
    """The experiment of a set of records, by the toolkit's one precedence rule.

    Parameters
    ----------
    records : iterable of TrialData
    experiment : Experiment, str or os.PathLike, optional
        An explicit experiment: every record must agree with it.

    Returns
    -------
    Experiment
        ``experiment`` if given; else the experiment the records' headers
        carry when they all agree, :data:`DEFAULT_EXPERIMENT` for records
        that carry none.

    Raises
    ------
    DataError
        Two records carry different experiments, or a record disagrees with
        the experiment (apparatus, trail, dt, disturbances, an undeclared
        trial): one line naming the file and the field.
    """
    records = list(records)
    if experiment is not None:
        exp = _as_experiment(experiment)
    else:
        exp, first = None, None
        for rec in records:
            own = record_experiment(rec) or EXPERIMENTS[DEFAULT_EXPERIMENT]
            if exp is None:
                exp, first = own, rec
            elif own != exp:
                src = rec.metadata.get("file") or "<record>"
                src0 = first.metadata.get("file") or "<record>"
                raise DataError(
                    f"{src}: carries experiment {own.name!r} ({own.short_hash}), but {src0} carries "
                    f"{exp.name!r} ({exp.short_hash}): fit them separately, or give one --experiment"
                )
        exp = exp or EXPERIMENTS[DEFAULT_EXPERIMENT]
    for rec in records:
        exp.check_record(rec)
    return exp


def check_params_apparatus(params, exp, *, source="parameters") -> None:
    """Refuse a parameter set whose fixed fields differ from an experiment's apparatus.

    Raises
    ------
    ParameterError
        One line naming the source and the first field that differs.
    """
    for n in FIXED:
        a, b = getattr(params, n), exp.apparatus[n]
        if not _close(a, b):
            unit = parameter_info(n)["unit"]
            raise ParameterError(
                f"{source}: fixed parameter {n} = {_fmt(a)} {unit} differs from the apparatus of "
                f"experiment {exp.name!r} ({_fmt(b)} {unit}); leave it out, or declare the apparatus "
                f"in an experiment file (steerfeel experiment show > mine.toml)"
            )


def read_record(path, *, driver=None, trial=None, experiment=None, raw=False, sampling=None, require_ids=False):
    """Read one record of a study: a steerfeel record file, or a raw log through an experiment's ``[logs]``.

    Parameters
    ----------
    path : str or os.PathLike
        ``.csv`` or ``.mat``.
    driver, trial : str and int, optional
        The ids a manifest gives; a steerfeel record's header must agree
        (and supplies them when they are not given).
    experiment : Experiment, str or os.PathLike, optional
        With ``raw=False``: when given, the record is checked against it
        and given its header (:meth:`Experiment.prepare`); without one the
        record is returned as read.  Required with ``raw=True``.
    raw : bool
        Read a raw simulator log (:meth:`Experiment.read_log`).
    sampling : {None, "auto", "mean", "resample"}
        The toolkit's sampling policy.
    require_ids : bool
        Refuse a steerfeel record whose header lacks the driver or trial
        that are not given.

    Raises
    ------
    DataError
        One line naming the file (and the column or row, or the header
        field that disagrees).
    """
    from steerfeel.io import read_trial_data

    if raw:
        if experiment is None:
            raise ParameterError("read_record: raw logs need an experiment with a [logs] table")
        return _as_experiment(experiment).read_log(path, driver=driver, trial=trial, sampling=sampling)
    rec = read_trial_data(path, sampling=sampling, require_ids=require_ids and (driver is None or trial is None))
    for key, value in (("driver", driver), ("trial", trial)):
        if value is None:
            continue
        stated = rec.metadata.get(key)
        if stated is not None and str(stated) != str(value):
            raise DataError(f"{os.fspath(path)}: header says {key} {stated!r}, the manifest {value!r}")
        rec.metadata[key] = value
    return rec if experiment is None else _as_experiment(experiment).prepare(rec)


def check_data(experiment, directory, *, sampling=None) -> list:
    """The dry run before a long fit: read every file of a cohort directory in an experiment.

    Each file of the manifest (``manifest.csv`` of raw logs read through
    the experiment's ``[logs]``, or steerfeel records) is read and checked
    against the experiment on its own, so every problem is found, not just
    the first.

    Parameters
    ----------
    experiment : Experiment, str or os.PathLike
    directory : str or os.PathLike
        The cohort directory.
    sampling : {None, "auto", "mean", "resample"}
        The toolkit's sampling policy.

    Returns
    -------
    list of dict
        Per file: ``file``, ``driver``, ``trial``, ``problem`` (one line, or
        None), and for a readable file ``log`` (the raw-log report: the
        log's sample period and jitter, the resampling ratio, offsets
        removed [SI], absent inputs) or None, ``rms`` (signal -> RMS over
        the identification window [SI]), ``design_rms`` (input -> the
        trial's design RMS [SI], None for ``std = "record"``) and
        ``record_stds`` (the stds a fit would estimate).  Drivers that lack
        a fit trial get one entry with ``file`` None and the problem.

    Raises
    ------
    DataError
        The manifest itself cannot be read (no manifest, a bad row).
    """
    from steerfeel.manifest import read_manifest

    exp = _as_experiment(experiment)
    manifest = read_manifest(directory)
    raw = manifest.kind == "csv" and exp.logs is not None
    out = []
    for e in manifest.entries:
        row = {
            "file": str(e.path),
            "driver": e.driver,
            "trial": e.trial,
            "problem": None,
            "log": None,
            "rms": {},
            "design_rms": {},
            "record_stds": {},
        }
        try:
            rec = read_record(e.path, driver=e.driver, trial=e.trial, experiment=exp, raw=raw, sampling=sampling)
            t = exp.trial(e.trial)
            row["log"] = rec.metadata.get("log")
            start, end = rec.metadata["windows"]["identification"]
            k = (rec.time >= start - 1e-6 * t.dt) & (rec.time < end - 1e-6 * t.dt)
            for name in ("theta_sw", *t.excited_inputs):
                row["rms"][name] = float(np.sqrt(np.mean(np.asarray(rec[name])[k] ** 2)))
            for d in t.disturbances:
                row["design_rms"][d.input] = None if d.from_record else float(d.std * d.unit_rms(t.dt))
            row["record_stds"] = exp.record_stds(rec)
        except (DataError, ParameterError) as exc:
            row["problem"] = " ".join(str(exc).split())
        out.append(row)
    for driver in dict.fromkeys(e.driver for e in manifest.entries):
        missing = [n for n in exp.fit_trials if n not in {e.trial for e in manifest.entries if e.driver == driver}]
        if missing:
            out.append(
                {
                    "file": None,
                    "driver": driver,
                    "trial": missing[0],
                    "problem": f"{manifest.path}: driver {driver} has no trial {missing[0]}, which experiment "
                    f"{exp.name!r} fits ([fit] trials: {', '.join(map(str, exp.fit_trials))})",
                    "log": None,
                    "rms": {},
                    "design_rms": {},
                    "record_stds": {},
                }
            )
    return out
