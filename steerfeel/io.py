"""Reading, writing and validating trial data; the toolkit's sampling policy.

A trial record is a :class:`TrialData`: a time vector [s], a dict of named
signals (at least ``r`` [m], ``T_d`` [N m] and ``theta_sw`` [rad]; names and
units from :mod:`steerfeel.signals`) and a metadata dict.  Two file formats
are supported, both round-tripping bit-exactly:

``.csv``
    Metadata header lines ``# key: <JSON value>`` (one per key), then one
    column header row ``time,r,T_d,theta_sw,...``, then the data written with
    ``'%.17g'``.  Data rows are numbered from 1 (the first line after the
    column header row) in error messages.
``.mat``
    One MATLAB variable per signal (``time``, ``r``, ...) as a column vector
    and a char variable ``metadata`` holding the metadata as JSON text
    (``jsondecode(metadata)`` in MATLAB).  Row numbers in error messages are
    1-based sample indices.

Every problem found while reading raises :class:`~steerfeel.errors.DataError`
with a one-line message that starts with the path as given and names the
column and data row where relevant.  Writes are atomic: the file is written to
a temporary file in the target directory and moved into place with
:func:`os.replace`, so a half-written file is never left behind.

Sampling policy (:func:`check_sampling`, used by the whole toolkit): the
jitter of a time vector is ``std(diff(time)) / mean(diff(time))``.

* jitter <= 1 %: action ``"mean"``; the mean time step is the sample period
  and the time stamps are kept;
* 1 % < jitter <= 10 %: action ``"resample"`` with a :class:`SamplingWarning`;
  the signals are linearly interpolated onto ``time[0] + k dt``;
* jitter > 10 %: :class:`~steerfeel.errors.DataError`.

``sampling="mean"`` or ``sampling="resample"`` (command-line option
``--sampling``) forces that action whatever the jitter.
"""

import copy as _copy
import math
import numbers
import os
import re
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.io

from steerfeel.errors import DataError, ParameterError, SteerfeelWarning
from steerfeel.files import (
    JSON_MAX_DEPTH,
    LOCK_NAME,
    TMP_PATTERN,
    atomic_open,
    atomic_write_json,
    atomic_write_text,
    check_lock,
    check_output_file,
    dumps_json,
    loads_json,
    output_lock,
    remove_temporary_files,
)
from steerfeel.files import display_path as _src
from steerfeel.files import os_reason as _os_reason
from steerfeel.files import shorten as _short
from steerfeel.signals import REQUIRED_LANECHANGE_COLUMNS, REQUIRED_TRIAL_COLUMNS, SIGNAL_UNITS

__all__ = [
    "SamplingWarning",
    "SamplingInfo",
    "TrialData",
    "LaneChangeRecord",
    "read_lanechange_data",
    "check_sampling",
    "resample_uniform",
    "read_trial_data",
    "load_mat",
    "write_trial_data",
    "atomic_open",
    "atomic_write_text",
    "atomic_write_json",
    "check_output_file",
    "output_lock",
    "check_lock",
    "remove_temporary_files",
    "LOCK_NAME",
    "loads_json",
    "TMP_PATTERN",
    "JSON_MAX_DEPTH",
    "JITTER_MEAN_LIMIT",
    "JITTER_RESAMPLE_LIMIT",
    "DT_CONSISTENCY_RTOL",
    "SAMPLING_OPTIONS",
    "MAX_MAGNITUDE",
]

JITTER_MEAN_LIMIT = 0.01
"""float: largest jitter [-] for which the mean time step is used as is."""

JITTER_RESAMPLE_LIMIT = 0.10
"""float: largest jitter [-] that is repaired by resampling; above it, refusal."""

DT_CONSISTENCY_RTOL = 1e-6
"""float: relative tolerance [-] within which a stated ``dt`` is kept."""

MAX_MAGNITUDE = 1e12
"""float: largest magnitude of a value in a record [SI]: beyond it a file is refused as corrupt (a time of
3e4 years, a force of 1e12 N), before any computation can overflow."""

SAMPLING_OPTIONS = ("auto", "mean", "resample")
"""tuple of str: allowed values of the ``sampling`` option (``None`` = auto)."""

_STANDARD_KEYS = ("trial", "driver", "dt", "seed", "units", "noise")
_META_LINE = re.compile(r"^# ([A-Za-z_][A-Za-z0-9_.\-]*): (.*)$")
_META_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_MAT_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")


class SamplingWarning(SteerfeelWarning):
    """The time stamps of a record are irregular (jitter above 1 %)."""


@dataclass(frozen=True)
class SamplingInfo:
    """Outcome of the sampling check of one time vector.

    Attributes
    ----------
    dt : float
        Sample period [s]: the mean time step ``(time[-1] - time[0]) / (n - 1)``.
    jitter : float
        ``std(diff(time)) / mean(diff(time))`` [-].
    action : str
        ``"mean"`` (time stamps kept, ``dt`` is the mean step) or
        ``"resample"`` (signals interpolated onto ``time[0] + k dt``).
    n_samples : int
        Number of samples on the chosen time base [-] (for ``"resample"`` the
        size of the uniform grid).
    forced : bool
        True if the action was forced by the ``sampling`` option.
    """

    dt: float
    jitter: float
    action: str
    n_samples: int
    forced: bool = False


# ----------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------


def _fmt(value):
    """Compact number for messages."""
    return f"{value:.6g}"


def _is_real(value):
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _is_int(value):
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _normalize_sampling_option(sampling):
    """Return ``None``, ``"mean"`` or ``"resample"``; ParameterError otherwise."""
    if sampling is None:
        return None
    if isinstance(sampling, str) and sampling in SAMPLING_OPTIONS:
        return None if sampling == "auto" else sampling
    raise ParameterError(f"--sampling: unknown value {sampling!r} (allowed: {', '.join(SAMPLING_OPTIONS)})")


def _check_min_duration(min_duration):
    if min_duration is None:
        return None
    if not _is_real(min_duration) or not math.isfinite(min_duration) or min_duration <= 0:
        raise ParameterError(f"--min-duration: expected a positive number of seconds, got {min_duration!r}")
    return float(min_duration)


def _check_time_increasing(time, source):
    """DataError naming the first data row where ``time`` does not increase."""
    bad = np.flatnonzero(np.diff(time) <= 0)
    if bad.size:
        k = int(bad[0]) + 1  # 0-based index of the offending sample
        raise DataError(
            f"{source}: column 'time', row {k + 1}: time is not strictly increasing "
            f"({time[k]!r} s follows {time[k - 1]!r} s)"
        )


def _grid_size(t0, t_end, dt):
    """Number of points of ``t0 + k dt`` covering ``[t0, t_end]`` (with a tolerance)."""
    x = (t_end - t0) / dt
    return int(math.floor(x * (1.0 + 2e-6) + 1e-9)) + 1


# ----------------------------------------------------------------------------
# sampling policy
# ----------------------------------------------------------------------------


def check_sampling(time, *, sampling=None, source="<data>"):
    """Apply the toolkit's sampling policy to a time vector.

    Parameters
    ----------
    time : array_like
        Time stamps [s], 1-D, finite, strictly increasing, at least 2.
    sampling : {None, "auto", "mean", "resample"}, optional
        ``None``/``"auto"`` applies the jitter rule; ``"mean"`` or
        ``"resample"`` forces that action whatever the jitter (a
        :class:`SamplingWarning` still states a jitter above 1 %).
    source : str, optional
        Name of the data (usually the file path) used in messages.

    Returns
    -------
    SamplingInfo
        Sample period ``dt`` [s] (mean time step), ``jitter`` [-], ``action``
        and ``n_samples`` on the chosen time base.

    Raises
    ------
    ParameterError
        ``sampling`` is not one of the allowed values.
    DataError
        Bad time vector, or jitter above 10 % and no forced action.

    Warns
    -----
    SamplingWarning
        Jitter above 1 % (the record is resampled, or a forced action is used).
    """
    forced = _normalize_sampling_option(sampling)
    t = np.asarray(time, dtype=float)
    if t.ndim != 1:
        raise DataError(f"{source}: time must be a 1-D vector (shape {t.shape})")
    if t.size < 2:
        raise DataError(f"{source}: fewer than 2 samples (found {t.size})")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        k = int(bad[0])
        raise DataError(f"{source}: column 'time', row {k + 1}: value is {_nonfinite_name(t[k])}")
    _check_time_increasing(t, source)

    n = t.size
    dt = float((t[-1] - t[0]) / (n - 1))
    jitter = float(np.std(np.diff(t)) / dt) if n > 2 else 0.0
    pct = f"{100.0 * jitter:.3g} %"

    if forced is None:
        if jitter <= JITTER_MEAN_LIMIT:
            action = "mean"
        elif jitter <= JITTER_RESAMPLE_LIMIT:
            action = "resample"
            warnings.warn(
                f"{source}: sampling jitter {pct} (std/mean of the time steps) is above "
                f"1 %; the signals are resampled linearly onto a uniform grid at "
                f"dt = {_fmt(dt)} s",
                SamplingWarning,
                stacklevel=2,
            )
        else:
            raise DataError(
                f"{source}: sampling jitter {pct} (std/mean of the time steps) exceeds "
                f"the 10 % limit; fix the time stamps or force a time base with "
                f"--sampling mean or --sampling resample"
            )
    else:
        action = forced
        if jitter > JITTER_MEAN_LIMIT:
            what = (
                "the mean time step is used and the time stamps are kept"
                if action == "mean"
                else "the signals are resampled linearly onto a uniform grid"
            )
            warnings.warn(
                f"{source}: sampling jitter {pct} (std/mean of the time steps) is above "
                f"1 %; --sampling {action}: {what} (dt = {_fmt(dt)} s)",
                SamplingWarning,
                stacklevel=2,
            )

    n_out = n if action == "mean" else _grid_size(t[0], t[-1], dt)
    return SamplingInfo(dt=dt, jitter=jitter, action=action, n_samples=n_out, forced=forced is not None)


def resample_uniform(time, signals, dt):
    """Linearly interpolate signals onto the uniform grid ``time[0] + k dt``.

    Parameters
    ----------
    time : array_like
        Time stamps [s], 1-D, strictly increasing, at least 2.
    signals : dict of str to array_like
        Signals sampled at ``time`` (each the same length as ``time``).
    dt : float
        Sample period of the grid [s], positive.

    Returns
    -------
    grid : numpy.ndarray
        ``time[0] + k dt`` for ``k = 0 .. K``, the largest ``K`` with the grid
        inside the record (up to a relative tolerance of 2e-6, beyond which
        the last value is held).
    resampled : dict of str to numpy.ndarray
        Each signal interpolated with :func:`numpy.interp`, same order.
    """
    t = np.asarray(time, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise DataError(f"<data>: time must be a 1-D vector of at least 2 samples (shape {t.shape})")
    if not _is_real(dt) or not math.isfinite(dt) or dt <= 0:
        raise ParameterError(f"dt: expected a positive number of seconds, got {dt!r}")
    _check_time_increasing(t, "<data>")
    dt = float(dt)
    grid = t[0] + np.arange(_grid_size(t[0], t[-1], dt)) * dt
    out = {}
    for name, values in signals.items():
        x = np.asarray(values, dtype=float)
        if x.shape != t.shape:
            raise DataError(f"<data>: column {name!r} has {x.size} samples but 'time' has {t.size}")
        out[name] = np.interp(grid, t, x)
    return grid, out


# ----------------------------------------------------------------------------
# metadata
# ----------------------------------------------------------------------------


def _validate_metadata(meta, source):
    """Check types of the standard metadata keys; return a normalised copy."""
    if not isinstance(meta, dict):
        raise DataError(f"{source}: metadata must be a JSON object (got {type(meta).__name__})")
    out = dict(meta)

    def bad(key, expected):
        raise DataError(f"{source}: metadata {key!r}: expected {expected}, got {_short(repr(out[key]))}")

    for key in out:
        if not isinstance(key, str) or not _META_KEY.match(key):
            raise DataError(f"{source}: metadata key {_short(repr(key))} is not a valid name")
    if "trial" in out and out["trial"] is not None:
        if not _is_int(out["trial"]):
            bad("trial", "an integer or null")
        out["trial"] = int(out["trial"])
    if "driver" in out and out["driver"] is not None and not isinstance(out["driver"], str):
        bad("driver", "a string or null")
    if "seed" in out and out["seed"] is not None:
        if not _is_int(out["seed"]) or out["seed"] < 0:
            bad("seed", "a non-negative integer or null")
        out["seed"] = int(out["seed"])
    if "noise" in out and out["noise"] is not None:
        if not isinstance(out["noise"], (bool, np.bool_)):
            bad("noise", "true, false or null")
        out["noise"] = bool(out["noise"])
    for key in ("dt", "duration"):
        if key in out and out[key] is not None:
            v = out[key]
            if not _is_real(v) or not math.isfinite(v) or v <= 0:
                bad(key, "a positive number of seconds or null")
    if "units" in out and out["units"] is not None:
        units = out["units"]
        if not isinstance(units, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in units.items()):
            bad("units", "an object of signal name to unit string")
        out["units"] = dict(units)
    if "windows" in out and out["windows"] is not None:
        windows = out["windows"]
        if not isinstance(windows, dict):
            bad("windows", "an object of window name to [start, end] in s")
        norm = {}
        for name, span in windows.items():
            ok = (
                isinstance(span, (list, tuple, np.ndarray))
                and len(span) == 2
                and all(_is_real(v) and math.isfinite(v) for v in span)
                and span[0] < span[1]
            )
            if not ok:
                raise DataError(
                    f"{source}: metadata 'windows': window {name!r} must be [start, end] "
                    f"in s with start < end, got {_short(repr(span))}"
                )
            norm[name] = [float(span[0]), float(span[1])]
        out["windows"] = norm
    if "sampling" in out and out["sampling"] is not None and not isinstance(out["sampling"], dict):
        bad("sampling", "an object")
    return out


def _fill_units(meta, columns, source):
    """Fill ``meta['units']`` from SIGNAL_UNITS; refuse a conflicting unit."""
    units = dict(meta.get("units") or {})
    for name in columns:
        known = SIGNAL_UNITS.get(name)
        if known is None:
            continue
        stated = units.get(name)
        if stated is not None and stated != known:
            raise DataError(
                f"{source}: metadata 'units': column {name!r} is in {stated!r} but steerfeel "
                f"uses {known!r}; convert the data"
            )
        units[name] = known
    meta["units"] = units


def _json_dumps(value, source, key=None):
    try:
        return dumps_json(value, indent=None, sort_keys=False)
    except (TypeError, ValueError) as exc:
        where = f"metadata {key!r}" if key is not None else "metadata"
        raise DataError(f"{source}: {where}: cannot be written as JSON ({_short(exc)})") from exc


# ----------------------------------------------------------------------------
# TrialData
# ----------------------------------------------------------------------------


@dataclass(eq=False, repr=False)
class TrialData:
    """One trial record: time, named signals and metadata.

    Parameters
    ----------
    time : numpy.ndarray
        Time stamps [s], 1-D float.
    signals : dict of str to numpy.ndarray
        Signals in SI units, angles in rad (see :data:`steerfeel.signals.SIGNAL_UNITS`),
        each the same length as ``time``; must include ``r`` [m], ``T_d``
        [N m] and ``theta_sw`` [rad].  Order is kept (it is the column order
        of written files).
    metadata : dict, optional
        Keys used by the toolkit: ``trial`` (int or None), ``driver`` (str or
        None), ``dt`` [s] (float; the mean time step if not given), ``seed``
        (int or None), ``units`` (dict name to unit; filled from
        ``SIGNAL_UNITS`` for known names, a conflicting unit is refused),
        ``noise`` (bool or None); free keys such as ``source``, ``file`` (set
        by the readers to the path read), ``sampling`` (dict: ``jitter``,
        ``action``, ...), ``windows`` (dict name to [start, end] [s]),
        ``duration`` [s].  Missing standard keys are set to None.

    Notes
    -----
    Signals are also reachable as attributes (``data.theta_sw``) unless the
    name clashes with an attribute or method, and by item (``data["theta_sw"]``,
    also ``data["time"]``).  The constructor copies the ``signals`` and
    ``metadata`` dicts (not the arrays).
    """

    time: np.ndarray
    signals: dict
    metadata: dict = field(default_factory=dict)

    required_columns = REQUIRED_TRIAL_COLUMNS
    """tuple of str: columns a record of this type must have (class attribute)."""

    def __post_init__(self):
        meta = self.metadata if self.metadata is not None else {}
        source = meta.get("file", "<data>") if isinstance(meta, dict) else "<data>"
        meta = _validate_metadata(meta, source)
        t = np.asarray(self.time, dtype=float)
        if t.ndim != 1:
            raise DataError(f"{source}: time must be a 1-D vector (shape {t.shape})")
        if not isinstance(self.signals, dict):
            raise DataError(f"{source}: signals must be a dict of name to array")
        sigs = {}
        for name, values in self.signals.items():
            if not isinstance(name, str) or not name:
                raise DataError(f"{source}: signal name {name!r} is not a non-empty string")
            if name == "time":
                raise DataError(f"{source}: 'time' is the time vector, not a signal")
            x = np.asarray(values, dtype=float)
            if x.ndim != 1 or x.size != t.size:
                raise DataError(f"{source}: column {name!r} has shape {x.shape} but 'time' has {t.size} samples")
            sigs[name] = x
        missing = [c for c in self.required_columns if c != "time" and c not in sigs]
        if missing:
            raise DataError(
                f"{source}: missing required column{'s' if len(missing) > 1 else ''} "
                f"{', '.join(repr(c) for c in missing)} (columns found: "
                f"{', '.join(['time', *sigs])})"
            )
        for key in _STANDARD_KEYS:
            meta.setdefault(key, None)
        if meta["dt"] is None and t.size >= 2:
            meta["dt"] = float((t[-1] - t[0]) / (t.size - 1))
        elif meta["dt"] is not None:
            meta["dt"] = float(meta["dt"])
        _fill_units(meta, ["time", *sigs], source)
        self.time = t
        self.signals = sigs
        self.metadata = meta

    # -- access ---------------------------------------------------------------

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        signals = self.__dict__.get("signals")
        if signals is not None and name in signals:
            return signals[name]
        raise AttributeError(f"'TrialData' object has no attribute or signal {name!r}")

    def __getitem__(self, name):
        if name == "time":
            return self.time
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r} (signals: {', '.join(self.signals)})") from None

    def __contains__(self, name):
        return name == "time" or name in self.signals

    def __repr__(self):
        m = self.metadata
        return (
            f"{type(self).__name__}(n_samples={self.n_samples}, dt={m.get('dt')!r}, "
            f"signals={self.names!r}, trial={m.get('trial')!r}, driver={m.get('driver')!r})"
        )

    @property
    def names(self):
        """list of str: signal names in order (without ``time``)."""
        return list(self.signals)

    @property
    def n_samples(self):
        """int: number of samples [-]."""
        return int(self.time.size)

    @property
    def dt(self):
        """float or None: sample period [s] (``metadata['dt']``)."""
        return self.metadata.get("dt")

    @property
    def duration(self):
        """float: record duration ``time[-1] - time[0] + dt`` [s]."""
        if self.n_samples == 0:
            return 0.0
        return float(self.time[-1] - self.time[0] + (self.dt or 0.0))

    def copy(self):
        """Return a deep copy (arrays and metadata copied)."""
        return type(self)(
            self.time.copy(),
            {k: v.copy() for k, v in self.signals.items()},
            _copy.deepcopy(self.metadata),
        )

    def window(self, name):
        """Return the part of the record inside a metadata window.

        Parameters
        ----------
        name : str
            Key of ``metadata['windows']``, e.g. ``"identification"``.

        Returns
        -------
        TrialData
            Samples with ``start <= time < end`` [s] (boundaries shifted by
            ``-1e-6 dt`` so that a time stamp that is a rounding error away
            from a boundary falls on the right side).  Its metadata has no
            ``windows``; ``window`` records ``{"name", "start", "end"}`` and
            ``duration`` is ``end - start``.

        Raises
        ------
        ParameterError
            Unknown window name.
        DataError
            The window lies outside the record.
        """
        windows = self.metadata.get("windows") or {}
        if name not in windows:
            known = ", ".join(windows) if windows else "none defined"
            raise ParameterError(f"unknown window {name!r} (windows: {known})")
        start, end = windows[name]
        dt = self.dt or 0.0
        eps = 1e-6 * dt
        source = self.metadata.get("file") or "<data>"
        if (
            self.n_samples == 0
            or start < self.time[0] - eps - 1e-3 * dt
            or (end > self.time[-1] + dt + eps + 1e-3 * dt)
        ):
            t0 = self.time[0] if self.n_samples else float("nan")
            t1 = self.time[-1] + dt if self.n_samples else float("nan")
            raise DataError(
                f"{source}: window {name!r} [{_fmt(start)}, {_fmt(end)}) s is outside the "
                f"record ({_fmt(t0)} to {_fmt(t1)} s)"
            )
        mask = (self.time >= start - eps) & (self.time < end - eps)
        meta = _copy.deepcopy(self.metadata)
        meta.pop("windows", None)
        meta["window"] = {"name": name, "start": start, "end": end}
        meta["duration"] = end - start
        return type(self)(
            self.time[mask].copy(),
            {k: v[mask].copy() for k, v in self.signals.items()},
            meta,
        )

    # -- construction ---------------------------------------------------------

    @classmethod
    def from_arrays(cls, time, *, metadata=None, **signals):
        """Build a record from arrays, checking their lengths.

        Parameters
        ----------
        time : array_like
            Time stamps [s], 1-D.
        metadata : dict, optional
            Metadata (see :class:`TrialData`); copied.
        **signals : array_like
            Signals by name, each the length of ``time``; at least ``r`` [m],
            ``T_d`` [N m] and ``theta_sw`` [rad].

        Returns
        -------
        TrialData
        """
        meta = _copy.deepcopy(metadata) if metadata is not None else {}
        return cls(np.array(time, dtype=float), {k: np.array(v, dtype=float) for k, v in signals.items()}, meta)

    @classmethod
    def from_csv(cls, path, *, sampling=None, min_duration=None, require_ids=False):
        """Read and validate a ``.csv`` trial file (see :func:`read_trial_data`)."""
        return _read_csv(path, sampling=sampling, min_duration=min_duration, require_ids=require_ids, record_type=cls)

    @classmethod
    def from_mat(cls, path, *, sampling=None, min_duration=None, require_ids=False):
        """Read and validate a ``.mat`` trial file (see :func:`read_trial_data`)."""
        return _read_mat(path, sampling=sampling, min_duration=min_duration, require_ids=require_ids, record_type=cls)

    # -- writing --------------------------------------------------------------

    def _columns(self, source):
        cols = ["time", *self.signals]
        for name in cols:
            if "," in name or name != name.strip() or name.startswith("#") or any(c in name for c in "\r\n\"'"):
                raise DataError(f"{source}: signal name {name!r} cannot be a CSV column name")
        return cols

    def to_csv(self, path):
        """Write the record as CSV, atomically.

        Parameters
        ----------
        path : str or os.PathLike
            Target file; its directory must exist.

        Notes
        -----
        Format: ``# key: <JSON>`` metadata lines, the header row
        ``time,<signal names>``, then rows formatted with ``'%.17g'`` (exact
        round trip of float64).
        """
        source = _src(path)
        cols = self._columns(source)
        lines = []
        for key, value in self.metadata.items():
            if not _META_KEY.match(key):
                raise DataError(f"{source}: metadata key {key!r} cannot be written")
            lines.append(f"# {key}: {_json_dumps(value, source, key)}")
        lines.append(",".join(cols))
        data = np.column_stack([self.time, *self.signals.values()]) if self.n_samples else None
        if data is not None:
            row_fmt = ",".join(["%.17g"] * len(cols))
            lines.extend(row_fmt % tuple(row) for row in data.tolist())
        text = "\n".join(lines) + "\n"
        with atomic_open(path, binary=False) as fh:
            fh.write(text)

    def to_mat(self, path):
        """Write the record as a MATLAB ``.mat`` file (v5), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            Target file; its directory must exist.

        Notes
        -----
        One variable per signal (``time``, ``r``, ...) as an n-by-1 double
        column vector, and ``metadata``: char row holding the metadata as JSON
        (``jsondecode(metadata)`` in MATLAB).
        """
        source = _src(path)
        variables = {"time": self.time.reshape(-1, 1)}
        for name, values in self.signals.items():
            if not _MAT_NAME.match(name) or name == "metadata":
                raise DataError(f"{source}: signal name {name!r} cannot be a MATLAB variable name")
            variables[name] = values.reshape(-1, 1)
        variables["metadata"] = _json_dumps(self.metadata, source)
        with atomic_open(path, binary=True) as fh:
            scipy.io.savemat(fh, variables, format="5", do_compression=False, oned_as="column")


# ----------------------------------------------------------------------------
# reading
# ----------------------------------------------------------------------------


def _nonfinite_name(value):
    if math.isnan(value):
        return "NaN"
    return "inf" if value > 0 else "-inf"


def _check_file(src):
    """DataError if the file is missing, a directory or empty."""
    try:
        st = os.stat(src)
    except FileNotFoundError:
        raise DataError(f"{src}: file not found") from None
    except OSError as exc:
        raise DataError(f"{src}: cannot read file ({_os_reason(exc)})") from exc
    if os.path.isdir(src):
        raise DataError(f"{src}: is a directory, not a data file")
    if st.st_size == 0:
        raise DataError(f"{src}: file is empty")


def _missing_columns_error(src, columns, required=REQUIRED_TRIAL_COLUMNS):
    missing = [c for c in required if c not in columns]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        hint = ""
        if len(columns) == 1 and any(d in columns[0] for d in ";\t|"):
            sep = next(d for d in ";\t|" if d in columns[0])
            hint = (
                f"; the header looks {sep!r}-separated, but steerfeel's record files are comma-separated "
                f"(a raw log with its own separator is read through an experiment's [logs] table, "
                f"docs/experiment.md)"
            )
        raise DataError(
            f"{src}: missing required column{plural} {', '.join(repr(c) for c in missing)} "
            f"(columns found: {', '.join(columns) if columns else 'none'}){hint}"
        )


def _check_ids(src, meta, require_ids):
    if not require_ids:
        return
    missing = [k for k in ("driver", "trial") if meta.get(k) is None]
    if missing:
        raise DataError(
            f"{src}: metadata header lacks {' and '.join(repr(k) for k in missing)}; "
            f"a cohort manifest can supply driver and trial for this file "
            f"(or add them as '# driver: \"D01\"' / '# trial: 1' lines)"
        )


def _read_csv(path, *, sampling, min_duration, require_ids, record_type):
    src = _src(path)
    _normalize_sampling_option(sampling)
    min_duration = _check_min_duration(min_duration)
    _check_file(src)
    try:
        with open(src, encoding="utf-8-sig", newline="") as fh:
            meta, columns, header_line = _read_csv_header(fh, src)
            meta = _validate_metadata(meta, src)
            _missing_columns_error(src, columns, record_type.required_columns)
            _check_ids(src, meta, require_ids)
            data = _read_csv_data(fh, src, columns, header_line)
    except UnicodeDecodeError:
        raise DataError(f"{src}: not a UTF-8 text file") from None
    except OSError as exc:
        raise DataError(f"{src}: cannot read file ({_os_reason(exc)})") from exc
    return _finish(src, columns, data, meta, sampling, min_duration, record_type)


def _read_csv_header(fh, src):
    """Metadata lines and the column header row: ``(metadata, columns, line number of the header)``."""
    meta = {}
    i = 0
    anything = False
    while True:
        line = fh.readline()
        if not line:
            if not anything:
                raise DataError(f"{src}: file is empty")
            raise DataError(f"{src}: no column header row after the metadata lines")
        i += 1
        line = line.rstrip("\r\n")
        if not line.strip():
            continue
        anything = True
        if not line.startswith("#"):
            break
        m = _META_LINE.match(line.rstrip())
        if m is None:
            raise DataError(
                f"{src}: line {i}: malformed metadata line (expected '# key: <JSON value>'): {_short(repr(line))}"
            )
        key, raw = m.group(1), m.group(2)
        if key in meta:
            raise DataError(f"{src}: line {i}: duplicate metadata key {key!r}")
        try:
            meta[key] = loads_json(raw, source=f"{src}: line {i}", what=f"metadata {key!r}")
        except ValueError as exc:
            if isinstance(exc, DataError):
                raise
            reason = getattr(exc, "msg", str(exc))
            raise DataError(
                f"{src}: line {i}: metadata {key!r}: value is not valid JSON ({reason}; strings "
                f"need double quotes): {_short(repr(raw))}"
            ) from None
    columns = [c.strip() for c in line.split(",")]
    for pos, name in enumerate(columns, start=1):
        if not name:
            raise DataError(f"{src}: line {i}: malformed column header row: empty column name at position {pos}")
        try:
            float(name)
        except ValueError:
            pass
        else:
            raise DataError(
                f"{src}: line {i}: malformed column header row: {name!r} is not a "
                f"column name (the first line after the metadata must name the columns)"
            )
    seen = set()
    for name in columns:
        if name in seen:
            raise DataError(f"{src}: line {i}: malformed column header row: duplicate column {name!r}")
        seen.add(name)
    return meta, columns, i


def _read_csv_data(fh, src, columns, header_line):
    """The data as a float array, one row per column, by numpy's C reader (streamed: no cell is kept as a
    string).

    Anything it refuses, and an empty row between data rows (which it would
    skip), is then located by a second, line-by-line pass for a one-line
    message naming the row and column.
    """
    ncol = len(columns)
    start = fh.tell()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data"
            arr = np.loadtxt(fh, delimiter=",", dtype=float, ndmin=2, comments=None)
    except ValueError:
        fh.seek(start)
        _scan_csv_rows(fh, src, columns)
        raise DataError(f"{src}: the data rows could not be read as numbers") from None
    if arr.size == 0:
        return np.empty((ncol, 0))
    if arr.shape[1] != ncol:
        fh.seek(start)
        _scan_csv_rows(fh, src, columns)
        raise DataError(f"{src}: {arr.shape[1]} values per row but {ncol} columns ({', '.join(columns)})")
    fh.seek(start)
    blank = None
    for k, line in enumerate(fh, start=1):  # an empty row between data rows is an error, trailing ones are not
        if not line.strip():
            blank = k if blank is None else blank
        elif blank is not None:
            raise DataError(f"{src}: row {blank}: empty row")
    arr = np.ascontiguousarray(arr.T)  # one row per column; the loaded copy is freed on return
    return arr


def _scan_csv_rows(fh, src, columns):
    """Raise the DataError of the first bad data row (wrong number of values, a cell that is not a number)."""
    ncol = len(columns)
    for k, line in enumerate(fh, start=1):
        line = line.rstrip("\r\n")
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != ncol:
            raise DataError(f"{src}: row {k}: {len(cells)} values but {ncol} columns ({', '.join(columns)})")
        for name, cell in zip(columns, cells):
            try:
                if "_" in cell:  # Python's float() reads 1_000; a data file should not
                    raise ValueError
                float(cell)
            except ValueError:
                if not cell.strip():
                    raise DataError(f"{src}: column {name!r}, row {k}: value is empty") from None
                raise DataError(
                    f"{src}: column {name!r}, row {k}: value {_short(repr(cell.strip()))} is not a number"
                ) from None


def load_mat(source) -> dict:
    """The variables of a MATLAB ``.mat`` file (v4 to v7), as :func:`scipy.io.loadmat` reads them.

    Parameters
    ----------
    source : str or os.PathLike
        The file.

    Returns
    -------
    dict
        ``name -> ndarray`` (not squeezed; char arrays as strings), with
        loadmat's ``__header__``, ``__version__`` and ``__globals__`` entries.

    Raises
    ------
    DataError
        A missing or unreadable file, a MAT v7.3 (HDF5) file, a corrupt file.
    """
    try:
        with open(source, "rb") as fh:
            return scipy.io.loadmat(fh, squeeze_me=False, chars_as_strings=True)
    except FileNotFoundError:
        raise DataError(f"{source}: file not found") from None
    except OSError as exc:
        raise DataError(f"{source}: cannot read file ({_os_reason(exc)})") from exc
    except NotImplementedError:
        raise DataError(f"{source}: MAT v7.3 (HDF5) files are not supported; save with -v7 in MATLAB") from None
    except Exception as exc:  # scipy raises various types on corrupt files
        raise DataError(f"{source}: not a readable MAT file ({_short(exc)})") from None


def _read_mat(path, *, sampling, min_duration, require_ids, record_type):
    src = _src(path)
    _normalize_sampling_option(sampling)
    min_duration = _check_min_duration(min_duration)
    _check_file(src)
    contents = load_mat(src)

    meta = {}
    if "metadata" in contents:
        raw = contents["metadata"]
        if not (isinstance(raw, np.ndarray) and raw.dtype.kind == "U" and raw.size <= 1):
            raise DataError(
                f"{src}: variable 'metadata' must be a char row holding JSON (use char(jsonencode(s)) in MATLAB)"
            )
        text = str(raw.ravel()[0]) if raw.size else "{}"
        try:
            meta = loads_json(text, source=src, what="variable 'metadata'") if text.strip() else {}
        except ValueError as exc:
            if isinstance(exc, DataError):
                raise
            raise DataError(f"{src}: variable 'metadata' is not valid JSON ({getattr(exc, 'msg', exc)})") from None
        if not isinstance(meta, dict):
            raise DataError(f"{src}: variable 'metadata' must be a JSON object")

    columns, vectors = [], []
    for name, value in contents.items():
        if name.startswith("__") or name == "metadata":
            continue
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
            kind = value.dtype.kind if isinstance(value, np.ndarray) else type(value).__name__
            raise DataError(f"{src}: column {name!r}: not a real numeric vector (MATLAB data kind {kind!r})")
        if value.ndim > 2 or (value.ndim == 2 and min(value.shape) > 1):
            raise DataError(f"{src}: column {name!r}: not a vector (size {'x'.join(map(str, value.shape))})")
        columns.append(name)
        vectors.append(value.astype(float).ravel())

    meta = _validate_metadata(meta, src)
    _missing_columns_error(src, columns, record_type.required_columns)
    _check_ids(src, meta, require_ids)
    n = vectors[columns.index("time")].size
    for name, vec in zip(columns, vectors):
        if vec.size != n:
            raise DataError(f"{src}: column {name!r} has {vec.size} samples but 'time' has {n}")
    data = np.vstack(vectors) if n else np.empty((len(columns), 0))
    del vectors
    return _finish(src, columns, data, meta, sampling, min_duration, record_type)


def _finish(src, columns, data, meta, sampling, min_duration, record_type):
    """Common checks after parsing; returns the validated TrialData.

    ``data`` holds one row per column (shape ``(n_columns, n_samples)``,
    C-contiguous); the record's signals are views of its rows, so reading a
    file holds its numbers once.
    """
    if not np.isfinite(data).all():
        bad = ~np.isfinite(data)
        flat = int(np.argmax(bad.T.ravel()))  # the first row, then the leftmost column
        k, j = divmod(flat, data.shape[0])
        raise DataError(f"{src}: column {columns[j]!r}, row {k + 1}: value is {_nonfinite_name(data[j, k])}")
    if data.size and (data.max() > MAX_MAGNITUDE or data.min() < -MAX_MAGNITUDE):
        flat = int(np.argmax((np.abs(data) > MAX_MAGNITUDE).T.ravel()))
        k, j = divmod(flat, data.shape[0])
        raise DataError(
            f"{src}: column {columns[j]!r}, row {k + 1}: value {data[j, k]:.6g} exceeds {MAX_MAGNITUDE:g} in "
            f"magnitude, more than any signal steerfeel reads can be in SI units"
        )
    n = data.shape[1]
    if n < 2:
        raise DataError(f"{src}: fewer than 2 samples (found {n})")
    jt = columns.index("time")
    time = data[jt]
    signals = {name: data[j] for j, name in enumerate(columns) if j != jt}
    _check_time_increasing(time, src)

    info = check_sampling(time, sampling=sampling, source=src)
    mean_dt = info.dt
    stated = meta.get("dt")
    record = {"jitter": info.jitter, "action": info.action, "forced": info.forced, "mean_dt": mean_dt}
    if stated is not None and abs(stated - mean_dt) <= DT_CONSISTENCY_RTOL * mean_dt:
        dt = float(stated)
    else:
        dt = mean_dt
        if stated is not None:
            record["stated_dt"] = float(stated)
            record["note"] = (
                f"stated dt {stated!r} s differs from the measured mean time step "
                f"{mean_dt!r} s by more than {DT_CONSISTENCY_RTOL:g} relative; the measured "
                f"mean is used"
            )
    if info.action == "resample":
        time, signals = resample_uniform(time, signals, dt)

    found = float(time[-1] - time[0] + dt)
    needed, why = None, None
    if min_duration is not None:
        needed, why = min_duration, "min_duration"
    else:
        if meta.get("duration") is not None:
            needed, why = float(meta["duration"]), "metadata 'duration'"
        windows = meta.get("windows") or {}
        if windows:
            last = max(windows, key=lambda w: windows[w][1])
            need_w = windows[last][1] - float(time[0])
            if needed is None or need_w > needed:
                needed, why = need_w, f"window {last!r} ends at {_fmt(windows[last][1])} s"
    if needed is not None and found < needed - (1e-3 * dt + 2e-6 * needed):
        raise DataError(
            f"{src}: record too short: {_fmt(needed)} s needed ({why}), found {_fmt(found)} s "
            f"(time {_fmt(time[0])} to {_fmt(time[-1])} s, dt = {_fmt(dt)} s)"
        )

    meta["dt"] = dt
    meta["sampling"] = record
    meta["file"] = src
    return record_type(time, signals, meta)


def _extension(src):
    return os.path.splitext(src)[1].lower()


def read_trial_data(path, *, sampling=None, min_duration=None, require_ids=False, record_type=None):
    """Read and validate a trial data file (``.csv`` or ``.mat``).

    Parameters
    ----------
    path : str or os.PathLike
        File to read; the format follows the extension.
    sampling : {None, "auto", "mean", "resample"}, optional
        Sampling policy option (see :func:`check_sampling`).
    min_duration : float, optional
        Shortest acceptable record [s]; if not given, the record must cover
        the metadata ``duration`` and the end of the last metadata window.
    require_ids : bool, optional
        Refuse a file whose metadata lacks ``driver`` or ``trial``.
    record_type : type, optional
        :class:`TrialData` (default) or a subclass such as
        :class:`LaneChangeRecord`; its ``required_columns`` are checked.

    Returns
    -------
    TrialData
        On a uniform grid if the sampling action is ``"resample"``;
        ``metadata['dt']`` [s] is the sample period (the stated one if within
        1e-6 relative of the mean time step, else the mean),
        ``metadata['sampling']`` records ``jitter``, ``action``, ``forced``,
        ``mean_dt`` (and ``stated_dt``/``note`` if the stated dt was
        overruled), ``metadata['file']`` the path read.

    Raises
    ------
    DataError
        Any problem with the file; one-line message naming the file and,
        where relevant, the column and the 1-based data row.
    ParameterError
        Invalid ``sampling`` or ``min_duration``.

    Warns
    -----
    SamplingWarning
        Sampling jitter above 1 %.
    """
    record_type = TrialData if record_type is None else record_type
    src = _src(path)
    ext = _extension(src)
    if ext == ".csv":
        return _read_csv(
            path, sampling=sampling, min_duration=min_duration, require_ids=require_ids, record_type=record_type
        )
    if ext == ".mat":
        return _read_mat(
            path, sampling=sampling, min_duration=min_duration, require_ids=require_ids, record_type=record_type
        )
    raise DataError(f"{src}: unknown file type {ext or '(no extension)'!r} (expected .csv or .mat)")


def write_trial_data(data, path):
    """Write a :class:`TrialData` atomically as ``.csv`` or ``.mat`` (by extension).

    Parameters
    ----------
    data : TrialData
        Record to write.
    path : str or os.PathLike
        Target file; its directory must exist.

    Raises
    ------
    DataError
        Unknown extension, or the file cannot be written (nothing is left
        behind in that case).
    """
    src = _src(path)
    ext = _extension(src)
    if ext == ".csv":
        data.to_csv(path)
    elif ext == ".mat":
        data.to_mat(path)
    else:
        raise DataError(f"{src}: unknown file type {ext or '(no extension)'!r} (expected .csv or .mat)")


class LaneChangeRecord(TrialData):
    """One lane-change log (papers 000 and 001): ``time`` [s], ``lane`` [m],
    ``wind`` [rad], ``error`` [m] (lane - y) and ``theta_sw`` [rad].

    The same container, file formats, validation and sampling policy as
    :class:`TrialData`; only the required columns differ.  Optional columns
    written by :func:`steerfeel.lanechange.simulate_lanechange`: ``y`` [m],
    ``h`` [m/s], ``psi`` [rad], ``remnant`` [rad].
    """

    required_columns = REQUIRED_LANECHANGE_COLUMNS


def read_lanechange_data(path, *, sampling=None, min_duration=None):
    """Read and validate a lane-change log (``.csv`` or ``.mat``).

    The toolkit's one reader (:func:`read_trial_data`) with
    ``record_type=LaneChangeRecord``: the sample period is the mean time
    step, as in the papers, and the jitter is recorded in
    ``metadata['sampling']``.

    Returns
    -------
    LaneChangeRecord
    """
    return read_trial_data(path, sampling=sampling, min_duration=min_duration, record_type=LaneChangeRecord)
