"""Raw simulator logs: the user's own columns, units and sample rate, read onto the analysis grid.

A raw log is a CSV (or ``.mat``) file with its own column names, units and
sample rate and no steerfeel header.  A :class:`LogFormat` (the ``[logs]``
table of an experiment file, docs/experiment.md) maps its columns to
steerfeel's signals, and :func:`read_log` turns one log into the arrays of a
trial record:

1. the columns are parsed by numpy's C reader (only the mapped ones; a bad
   cell is then located and named by row and column);
2. each channel is converted to SI: ``value = sign * scale * unit_factor *
   raw`` (:data:`UNITS`); the time stamps are shifted to start at 0;
3. the toolkit's sampling policy (:func:`steerfeel.io.check_sampling`) is
   applied to the log's own time stamps (jitter above 1 % is resampled
   linearly, above 10 % refused);
4. the log is brought down to the experiment's analysis period ``dt`` by an
   anti-alias, zero-phase FIR decimation (:func:`decimate`): an integer
   ratio ``q = dt / dt_log`` by ``scipy.signal.resample_poly(x, 1, q)``,
   another ratio by the rational ``resample_poly(x, p, q)`` with a
   :class:`~steerfeel.io.SamplingWarning`; a log slower than ``dt`` is refused;
5. the log is cut to the trial's duration; inputs the trial does not excite
   may be absent (read as zero);
6. the constant sensor offsets of the channels listed in ``offsets`` (their
   mean over the trial's discard window) are removed and reported.

The decimation filter is a Kaiser-window FIR with 80 dB stopband
attenuation, passband edge at 0.8 and stopband edge at 1.2 times the new
Nyquist frequency; its passband error (the deviation of the zero-phase gain
from 1) is below :data:`PASSBAND_ERROR` up to :data:`PASSBAND_EDGE` times the
new Nyquist frequency (tests/model/test_logs.py measures it).  Aliasing into that
band is attenuated by at least 80 dB.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import scipy.io
import scipy.signal

from steerfeel.errors import DataError, ParameterError
from steerfeel.io import SamplingWarning, check_sampling, load_mat, resample_uniform

__all__ = [
    "UNITS",
    "LOG_SIGNALS",
    "PASSBAND_EDGE",
    "PASSBAND_ERROR",
    "RATIO_RTOL",
    "Channel",
    "LogFormat",
    "LogReport",
    "decimate",
    "decimation_filter",
    "read_log",
]

UNITS = {
    "time": {"s": 1.0, "ms": 1e-3, "us": 1e-6},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0, "mrad": 1e-3},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "torque": {"N m": 1.0, "Nm": 1.0, "N mm": 1e-3, "N cm": 1e-2, "kN m": 1e3},
    "force": {"N": 1.0, "kN": 1e3},
}
"""dict: unit name -> factor to SI, by dimension (time [s], angle [rad], length [m], torque [N m], force [N])."""

LOG_SIGNALS = {"time": "time", "theta_sw": "angle", "r": "length", "T_d": "torque", "F_y": "force", "M_z": "torque"}
"""dict of str to str: the signals a raw log can supply, and their dimension (see :data:`UNITS`)."""

_SI = {"time": "s", "angle": "rad", "length": "m", "torque": "N m", "force": "N"}

PASSBAND_EDGE = 0.8
"""float: fraction of the new Nyquist frequency up to which :data:`PASSBAND_ERROR` holds [-]."""

PASSBAND_ERROR = 2e-4
"""float: largest deviation of the decimation filter's zero-phase gain from 1 in its passband [-]."""

STOPBAND_DB = 80.0
"""float: least stopband attenuation of the decimation filter [dB], from 1.2 times the new Nyquist frequency."""

RATIO_RTOL = 1e-4
"""float: relative tolerance [-] within which ``dt / dt_log`` counts as an integer."""


@dataclass(frozen=True)
class Channel:
    """How one steerfeel signal is read from a log column.

    Attributes
    ----------
    column : str
        Column (CSV) or variable (``.mat``) name in the log.
    unit : str
        Unit of the column, one of :data:`UNITS` for the signal's dimension.
    sign : float
        +1 or -1 (a sensor positive to the right gives ``sign = -1``: steerfeel
        is left positive).
    scale : float
        Extra positive factor (a gain the logger applied), default 1.
    """

    column: str
    unit: str
    sign: float = 1.0
    scale: float = 1.0

    def factor(self, signal: str) -> float:
        """Factor from the column's values to SI [SI unit / column unit]."""
        return self.sign * self.scale * UNITS[LOG_SIGNALS[signal]][self.unit]


@dataclass(frozen=True, kw_only=True)
class LogFormat:
    """How raw logs are read (the ``[logs]`` table of an experiment).

    Attributes
    ----------
    channels : dict of str to Channel
        ``time`` and ``theta_sw`` required; ``r``, ``T_d``, ``F_y``, ``M_z``
        for the inputs the trials excite.
    offsets : tuple of str
        Channels whose constant sensor offset (the mean over the trial's
        discard window) is removed.
    delimiter : str
        CSV field separator (default ``","``).
    header_row : int
        1-based line of the column names (default 1).
    data_row : int
        1-based line of the first data row (default ``header_row + 1``; a
        units row under the header is skipped with ``data_row = 3``).
    """

    channels: dict
    offsets: tuple = ()
    delimiter: str = ","
    header_row: int = 1
    data_row: int = 0

    def __post_init__(self):
        chans = dict(self.channels)
        for name, ch in chans.items():
            if name not in LOG_SIGNALS:
                raise ParameterError(f"[logs]: unknown signal {name!r} (known: {', '.join(LOG_SIGNALS)})")
            dim = LOG_SIGNALS[name]
            if ch.unit not in UNITS[dim]:
                raise ParameterError(
                    f"[logs] {name}: unknown unit {ch.unit!r} for a {dim} (known: "
                    f"{', '.join(repr(u) for u in UNITS[dim])})"
                )
            if ch.sign not in (1.0, -1.0):
                raise ParameterError(f"[logs] {name}: sign must be 1 or -1, got {ch.sign!r}")
            if not (math.isfinite(ch.scale) and ch.scale > 0):
                raise ParameterError(f"[logs] {name}: scale must be a positive number, got {ch.scale!r}")
            if not isinstance(ch.column, str) or not ch.column.strip():
                raise ParameterError(f"[logs] {name}: column must be a non-empty name, got {ch.column!r}")
        for req in ("time", "theta_sw"):
            if req not in chans:
                raise ParameterError(f"[logs]: no column given for {req!r} (required)")
        if chans["time"].sign != 1.0:
            raise ParameterError("[logs] time: sign must be 1")
        columns = [ch.column for ch in chans.values()]
        dup = sorted({c for c in columns if columns.count(c) > 1})
        if dup:
            raise ParameterError(f"[logs]: column {dup[0]!r} is mapped to two signals")
        offsets = tuple(self.offsets)
        for name in offsets:
            if name not in chans or name == "time":
                raise ParameterError(
                    f"[logs] offsets: {name!r} is not a mapped signal other than time "
                    f"(mapped: {', '.join(n for n in chans if n != 'time')})"
                )
        if len(set(offsets)) != len(offsets):
            raise ParameterError("[logs] offsets: a channel is listed twice")
        if not isinstance(self.delimiter, str) or len(self.delimiter) != 1 or self.delimiter in '\r\n"#.-+0123456789eE':
            raise ParameterError(
                f"[logs] delimiter: expected one character such as ',', ';' or a tab, got {self.delimiter!r}"
            )
        for key in ("header_row", "data_row"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ParameterError(f"[logs] {key}: expected a positive line number, got {v!r}")
        if self.header_row < 1:
            raise ParameterError(f"[logs] header_row: expected a positive line number, got {self.header_row!r}")
        data_row = self.data_row or self.header_row + 1
        if data_row <= self.header_row:
            raise ParameterError(f"[logs] data_row ({data_row}) must come after header_row ({self.header_row})")
        object.__setattr__(self, "channels", chans)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "data_row", data_row)

    @property
    def signals(self) -> tuple:
        """The mapped signals other than time."""
        return tuple(n for n in self.channels if n != "time")

    @classmethod
    def from_dict(cls, data: dict) -> LogFormat:
        """From the ``[logs]`` table of an experiment file (unknown keys refused).

        A channel is a column name (SI unit) or a table ``{column, unit, sign,
        scale}``; the time's unit defaults to ``s``, the others' to the SI unit
        of their dimension.
        """
        if not isinstance(data, dict):
            raise ParameterError("[logs] must be a table")
        known = {"offsets", "delimiter", "header_row", "data_row", *LOG_SIGNALS}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ParameterError(f"[logs]: unknown key {unknown[0]!r} (known: {', '.join(sorted(known))})")
        chans = {}
        for name in LOG_SIGNALS:
            if name not in data:
                continue
            spec = data[name]
            si = _SI[LOG_SIGNALS[name]]
            if isinstance(spec, str):
                chans[name] = Channel(spec, si)
                continue
            if not isinstance(spec, dict):
                raise ParameterError(
                    f"[logs] {name}: expected a column name or {{ column = ..., unit = ... }}, got {spec!r}"
                )
            bad = sorted(set(spec) - {"column", "unit", "sign", "scale"})
            if bad:
                raise ParameterError(f"[logs] {name}: unknown key {bad[0]!r} (known: column, unit, sign, scale)")
            if "column" not in spec:
                raise ParameterError(f"[logs] {name}: no column")
            unit = spec.get("unit", si)
            if not isinstance(unit, str):
                raise ParameterError(f"[logs] {name}: unit must be a string, got {unit!r}")
            nums = {}
            for key in ("sign", "scale"):
                v = spec.get(key, 1.0)
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ParameterError(f"[logs] {name}: {key} must be a number, got {v!r}")
                nums[key] = float(v)
            chans[name] = Channel(spec["column"], unit, nums["sign"], nums["scale"])
        offsets = data.get("offsets", [])
        if not isinstance(offsets, list) or not all(isinstance(o, str) for o in offsets):
            raise ParameterError(f"[logs] offsets: expected a list of signal names, got {offsets!r}")
        delimiter = data.get("delimiter", ",")
        header_row = data.get("header_row", 1)
        data_row = data.get("data_row", 0)
        return cls(
            channels=chans, offsets=tuple(offsets), delimiter=delimiter, header_row=header_row, data_row=data_row
        )

    def to_dict(self) -> dict:
        """The ``[logs]`` table (inverse of :meth:`from_dict`)."""
        out = {}
        for name, ch in self.channels.items():
            entry = {"column": ch.column, "unit": ch.unit}
            if ch.sign != 1.0:
                entry["sign"] = ch.sign
            if ch.scale != 1.0:
                entry["scale"] = ch.scale
            out[name] = entry
        out["offsets"] = list(self.offsets)
        out["delimiter"] = self.delimiter
        out["header_row"] = self.header_row
        out["data_row"] = self.data_row
        return out


@dataclass(frozen=True)
class LogReport:
    """What :func:`read_log` did to one log.

    Attributes
    ----------
    log_dt : float
        Mean sample period of the log [s].
    jitter : float
        ``std/mean`` of the log's time steps [-].
    action : str
        Sampling policy action on the log's own time stamps (``"mean"`` or ``"resample"``).
    ratio : tuple of int
        ``(up, down)`` of the resampling to the analysis period (``(1, 1)``:
        none; ``(1, q)``: integer decimation).
    n_log : int
        Samples in the log [-].
    offsets : dict
        Offset removed per channel [SI unit of the channel].
    absent : tuple of str
        Mapped inputs absent from the log, read as zero.
    trimmed : float
        Seconds of log after the trial's duration that were dropped [s].
    """

    log_dt: float
    jitter: float
    action: str
    ratio: tuple
    n_log: int
    offsets: dict = field(default_factory=dict)
    absent: tuple = ()
    trimmed: float = 0.0

    def to_dict(self) -> dict:
        return {
            "log_dt": self.log_dt,
            "jitter": self.jitter,
            "action": self.action,
            "ratio": list(self.ratio),
            "n_log": self.n_log,
            "offsets": dict(self.offsets),
            "absent": list(self.absent),
            "trimmed": self.trimmed,
        }


# ----------------------------------------------------------------------------
# decimation
# ----------------------------------------------------------------------------


def decimation_filter(up: int, down: int) -> np.ndarray:
    """FIR taps of the anti-alias filter of ``resample_poly(x, up, down)``.

    Kaiser window, :data:`STOPBAND_DB` attenuation, transition band from
    0.8 to 1.2 times the output Nyquist frequency (at the upsampled rate);
    unit gain at 0 Hz (``resample_poly`` multiplies the taps by ``up``).
    """
    m = max(int(up), int(down))
    nyq_out = 1.0 / m  # output Nyquist as a fraction of the upsampled Nyquist
    width = 0.4 * nyq_out
    numtaps, beta = scipy.signal.kaiserord(STOPBAND_DB + 5.0, width)  # Kaiser's formula is approximate: margin
    numtaps |= 1  # odd: a symmetric filter with an integer delay
    return scipy.signal.firwin(numtaps, nyq_out, window=("kaiser", beta))


def decimate(x, up: int, down: int) -> np.ndarray:
    """Zero-phase anti-alias resampling of the columns of ``x`` by ``up/down``.

    ``scipy.signal.resample_poly`` with :func:`decimation_filter` (its delay
    compensated: zero phase) and ``padtype="line"`` (no start or end
    transient for a signal with a trend).
    """
    x = np.asarray(x, float)
    if up == down == 1:
        return x.copy()
    return scipy.signal.resample_poly(x, up, down, axis=0, window=decimation_filter(up, down), padtype="line")


def _ratio(dt, log_dt, source):
    q = dt / log_dt
    if q < 1.0 - RATIO_RTOL:
        raise DataError(
            f"{source}: the log is sampled every {log_dt:.6g} s, slower than the experiment's "
            f"analysis period dt = {dt:.6g} s; declare a larger dt or log faster"
        )
    if abs(q - round(q)) <= RATIO_RTOL * q:
        return 1, int(round(q))
    frac = Fraction(q).limit_denominator(1000)
    return frac.denominator, frac.numerator


# ----------------------------------------------------------------------------
# parsing
# ----------------------------------------------------------------------------


def _split(line, delimiter):
    return [c.strip().strip('"') for c in line.rstrip("\r\n").split(delimiter)]


def _open_text(source):
    try:
        return open(source, encoding="utf-8-sig", newline="")
    except FileNotFoundError:
        raise DataError(f"{source}: file not found") from None
    except OSError as exc:
        raise DataError(f"{source}: cannot read file ({exc.strerror or type(exc).__name__})") from None


def _csv_header(source, fmt):
    """The column names of a CSV log (its ``header_row``)."""
    with _open_text(source) as fh:
        header = None
        try:
            for _ in range(fmt.header_row):
                header = fh.readline()
        except UnicodeDecodeError:
            raise DataError(f"{source}: not a UTF-8 text file") from None
    if not header or not header.strip():
        raise DataError(f"{source}: no column header at line {fmt.header_row} ([logs] header_row)")
    return _split(header, fmt.delimiter), header


def _missing_column(source, column, columns, header, fmt, what="column"):
    hint = ""
    if header is not None and len(columns) == 1:
        for d in (";", "\t", ",", "|"):
            if d != fmt.delimiter and d in header:
                hint = f"; the header looks {d!r}-separated: set [logs] delimiter = {d!r}"
                break
    shown = ", ".join(columns[:12]) + (" ..." if len(columns) > 12 else "")
    return DataError(f"{source}: {what} {column!r} named in [logs] is missing ({what}s found: {shown}){hint}")


def _read_csv_columns(source, fmt, columns, wanted):
    """``{column: float array}`` of the wanted columns of a CSV log (only those are parsed)."""
    index = [columns.index(c) for c in wanted]
    with _open_text(source) as fh:
        for _ in range(fmt.data_row - 1):
            fh.readline()
        start = fh.tell()
        try:
            arr = np.loadtxt(fh, delimiter=fmt.delimiter, usecols=index, dtype=float, ndmin=2, quotechar='"')
        except (ValueError, UnicodeDecodeError):
            fh.seek(start)
            _locate_bad_cell(fh, fmt, columns, index, source)
            raise DataError(f"{source}: the data could not be read as numbers") from None
    if arr.shape[0] == 0:
        raise DataError(f"{source}: no data rows from line {fmt.data_row}")
    return {c: np.ascontiguousarray(arr[:, j]) for j, c in enumerate(wanted)}


def _locate_bad_cell(fh, fmt, columns, index, source):
    """Raise the DataError naming the first line and column that is not a number."""
    try:
        for k, line in enumerate(fh, start=fmt.data_row):
            if not line.strip():
                raise DataError(f"{source}: line {k}: empty row")
            cells = _split(line, fmt.delimiter)
            if len(cells) <= max(index):
                raise DataError(
                    f"{source}: line {k}: {len(cells)} values, but column {columns[max(index)]!r} is "
                    f"number {max(index) + 1}"
                )
            for j in index:
                cell = cells[j]
                try:
                    if "_" in cell:  # Python's float() reads 1_000; numpy's reader does not
                        raise ValueError
                    float(cell)
                except ValueError:
                    raise DataError(
                        f"{source}: line {k}, column {columns[j]!r}: {cell[:40]!r} is not a number"
                    ) from None
    except UnicodeDecodeError:
        raise DataError(f"{source}: not a UTF-8 text file") from None


def _mat_contents(source):
    return {k: v for k, v in load_mat(source).items() if not k.startswith("__")}


def _mat_columns(source, contents, wanted):
    out = {}
    for c in wanted:
        v = contents[c]
        if (
            not isinstance(v, np.ndarray)
            or v.dtype.kind not in "biuf"
            or v.ndim > 2
            or (v.ndim == 2 and min(v.shape) > 1)
        ):
            raise DataError(f"{source}: variable {c!r} is not a real numeric vector")
        out[c] = v.astype(float).ravel()
    sizes = {a.size for a in out.values()}
    if len(sizes) > 1:
        raise DataError(
            f"{source}: the variables have different lengths ({', '.join(f'{c} {a.size}' for c, a in out.items())})"
        )
    return out


# ----------------------------------------------------------------------------
# the reader
# ----------------------------------------------------------------------------


def read_log(path, fmt: LogFormat, *, dt: float, duration: float, excited=(), windows=None, sampling=None):
    """Read one raw log onto the analysis grid ``k dt`` (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The log, ``.csv`` or ``.mat``.
    fmt : LogFormat
        Column mapping, units, offsets.
    dt : float
        Analysis sample period [s].
    duration : float
        Length of the trial [s]; a longer log is cut to it.
    excited : sequence of str
        Inputs the trial excites: they must be in the log.  Other inputs
        absent from the log are zero.
    windows : dict, optional
        The trial's windows ``name -> (start, end)`` [s]; ``discard`` is the
        window over which offsets are measured (required when
        ``fmt.offsets`` is not empty).
    sampling : {None, "auto", "mean", "resample"}
        The toolkit's sampling policy on the log's own time stamps.

    Returns
    -------
    time : numpy.ndarray
        ``k dt`` [s].
    signals : dict of str to numpy.ndarray
        ``r`` [m], ``T_d`` [N m], ``theta_sw`` [rad], and ``F_y`` [N],
        ``M_z`` [N m] when mapped or excited; SI units.
    report : LogReport

    Raises
    ------
    DataError
        One line naming the file and the column or row: missing file or
        column, a cell that is not a number, non-finite values, irregular or
        slow sampling, a log shorter than the windows.
    """
    source = os.fspath(path)
    ext = os.path.splitext(source)[1].lower()
    if os.path.isdir(source):
        raise DataError(f"{source}: is a directory, not a log file")
    excited = tuple(excited)
    unmapped = [s for s in excited if s not in fmt.channels]
    if unmapped:
        raise DataError(f"{source}: the trial excites {unmapped[0]!r} but [logs] maps no column to it")
    required = ("time", "theta_sw", *excited)
    if ext == ".csv":
        columns, header = _csv_header(source, fmt)
        what = "column"
    elif ext == ".mat":
        contents = _mat_contents(source)
        columns, header, what = list(contents), None, "variable"
    else:
        raise DataError(f"{source}: unknown file type {ext or '(no extension)'!r} (expected .csv or .mat)")
    present = [s for s, ch in fmt.channels.items() if ch.column in columns]
    for s in required:
        if s not in present:
            raise _missing_column(source, fmt.channels[s].column, columns, header, fmt, what)
    absent = tuple(s for s in fmt.channels if s not in present)
    wanted = [fmt.channels[s].column for s in present]
    cols = _read_csv_columns(source, fmt, columns, wanted) if ext == ".csv" else _mat_columns(source, contents, wanted)
    signals_wanted = present
    raw = {s: cols[fmt.channels[s].column] for s in signals_wanted}
    for s, x in raw.items():
        bad = np.flatnonzero(~np.isfinite(x))
        if bad.size:
            where = f"line {fmt.data_row + int(bad[0])}" if ext == ".csv" else f"sample {int(bad[0]) + 1}"
            raise DataError(f"{source}: {where}, {what} {fmt.channels[s].column!r}: value is {float(x[bad[0]])!r}")
    t = raw.pop("time") * fmt.channels["time"].factor("time")
    n_log = t.size
    if n_log < 2:
        raise DataError(f"{source}: fewer than 2 samples (found {n_log})")
    info = check_sampling(t, sampling=sampling, source=source)
    values = {s: x * fmt.channels[s].factor(s) for s, x in raw.items()}
    t = t - t[0]
    if info.action == "resample":
        t, values = resample_uniform(t, values, info.dt)
    up, down = _ratio(dt, info.dt, source)
    if (up, down) != (1, 1):
        if up != 1:
            warnings.warn(
                f"{source}: the log's sample period {info.dt:.6g} s is not a whole fraction of dt = "
                f"{dt:.6g} s; resampled by {up}/{down} (rational polyphase resampling)",
                SamplingWarning,
                stacklevel=2,
            )
        names = list(values)
        stacked = decimate(np.column_stack([values[s] for s in names]), up, down)
        values = {s: stacked[:, j] for j, s in enumerate(names)}
    n = next(iter(values.values())).size
    ends = dict(windows or {})
    need = max((float(end) for _, end in ends.values()), default=0.0)
    if n * dt < need - 0.5 * dt:
        last = max(ends, key=lambda w: ends[w][1])
        raise DataError(
            f"{source}: log too short: {need:g} s needed (window {last!r} ends there), found "
            f"{n * dt:g} s at dt = {dt:g} s"
        )
    n_keep = min(n, int(round(float(duration) / dt)))
    trimmed = float((n - n_keep) * dt)
    values = {s: x[:n_keep] for s, x in values.items()}
    offsets = {}
    if fmt.offsets:
        if not windows or "discard" not in windows:
            raise DataError(f"{source}: [logs] offsets need the trial's discard window, and this trial has none")
        a, b = windows["discard"]
        k0, k1 = int(round(a / dt)), int(round(b / dt))
        for s in fmt.offsets:
            if s in values:
                offsets[s] = float(np.mean(values[s][k0:k1]))
                values[s] = values[s] - offsets[s]
    signals = {}
    for s in ("r", "T_d", "F_y", "M_z"):
        if s in values:
            signals[s] = values[s]
        elif s in ("r", "T_d") or s in fmt.channels:
            signals[s] = np.zeros(n_keep)
    signals["theta_sw"] = values["theta_sw"]
    report = LogReport(
        log_dt=float(info.dt),
        jitter=float(info.jitter),
        action=info.action,
        ratio=(up, down),
        n_log=int(n_log),
        offsets=offsets,
        absent=absent,
        trimmed=trimmed,
    )
    return np.arange(n_keep) * float(dt), signals, report
