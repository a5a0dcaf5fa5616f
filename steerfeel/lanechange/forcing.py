"""The lane-change forcing function: a step sequence of desired lane centres.

In the simulator of [1]_ (sections 1 and 3) and [2]_ (section III.A) the
driver is instructed to change lane at defined intervals on a straight
motorway; the forcing function of the closed loop is the desired lateral
position, a step from one lane centre to the next at each instruction.
:func:`lane_sequence` draws such a sequence with random holds;
:func:`trim_start` gives the start of the part kept for identification
([1]_ section 5 removes the first two lane changes).

Lateral positions are in [m], left positive; times in [s].

References
----------
.. [1] "A Simple State-Space Model of Human Driver Applicable to Windy
   Conditions" (lane-change driving simulator with wind; sections 3 to 5).
.. [2] "Comparison of Direct and Indirect Identification of a Human Driver
   Model" (same experiment; section III.A).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from steerfeel.errors import ParameterError

__all__ = ["LaneSequence", "lane_sequence", "trim_start"]


def _readonly(x):
    x = np.array(x, dtype=float)
    x.setflags(write=False)
    return x


@dataclass(frozen=True)
class LaneSequence:
    """A desired-lane forcing function sampled at a fixed period.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Sample times ``k Ts`` [s], from 0.
    lane : ndarray, shape (n,)
        Desired lateral position [m] (left positive): a lane centre
        ``i lane_width``, ``i = 0 ... n_lanes - 1``, piecewise constant.
    change_times : ndarray, shape (m,)
        Instants [s] at which the desired lane switches: each is a sample
        time ``time[k]`` with ``lane[k] != lane[k - 1]``, and there are no
        other switches.  Increasing.
    lane_width : float
        Distance between adjacent lane centres [m].

    The arrays are read-only.
    """

    time: np.ndarray
    lane: np.ndarray
    change_times: np.ndarray
    lane_width: float

    def __post_init__(self):
        object.__setattr__(self, "time", _readonly(self.time))
        object.__setattr__(self, "lane", _readonly(self.lane))
        object.__setattr__(self, "change_times", _readonly(self.change_times))
        object.__setattr__(self, "lane_width", float(self.lane_width))


def _positive(name, value, func):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{func}: {name} = {value!r} is not a number") from None
    if not math.isfinite(value) or value <= 0.0:
        raise ParameterError(f"{func}: {name} = {value!r} must be finite and > 0")
    return value


def _integer(name, value, func, *, minimum):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ParameterError(f"{func}: {name} = {value!r} must be an integer >= {minimum}")
    return int(value)


def lane_sequence(duration, Ts, *, lane_width=3.5, hold=(6.0, 12.0), n_lanes=2, seed):
    """Random step sequence of desired lane centres ([1]_, [2]_ forcing function).

    The desired position starts at lane centre 0 and, after each hold,
    steps to an adjacent lane centre (``0, lane_width, ...,
    (n_lanes - 1) lane_width``; with two lanes it alternates, with more it
    moves to a uniformly drawn adjacent lane, the only one at the outer
    lanes).  Each hold is drawn uniformly from the sample multiples
    ``k Ts`` in ``[hold[0], hold[1]]`` (so every change falls on a sample
    and every hold lies within the bounds).  A change is recorded only if
    it falls inside the record.

    Parameters
    ----------
    duration : float
        Record length [s]; ``n = round(duration / Ts)`` samples, >= 1.
    Ts : float
        Sample period [s], finite and > 0.
    lane_width : float, optional
        Distance between adjacent lane centres [m] (default 3.5 m, our
        choice of a motorway lane).
    hold : tuple of float, optional
        ``(min, max)`` time between lane changes [s], ``0 < min <= max``,
        containing at least one sample multiple.  Default ``(6, 12)`` s, our
        choice ([1]_ and [2]_ state only "defined intervals").
    n_lanes : int, optional
        Number of lanes, >= 2.
    seed : int
        Non-negative seed of ``numpy.random.default_rng(seed)``; the same
        seed gives the same sequence, and a longer record extends a shorter
        one.

    Returns
    -------
    LaneSequence

    Raises
    ------
    ParameterError
        A bad option (the message names it).
    """
    func = "lane_sequence"
    duration = _positive("duration", duration, func)
    Ts = _positive("Ts", Ts, func)
    n = int(round(duration / Ts))
    if n < 1:
        raise ParameterError(f"lane_sequence: duration = {duration!r} s is shorter than half a sample (Ts = {Ts!r} s)")
    lane_width = _positive("lane_width", lane_width, func)
    n_lanes = _integer("n_lanes", n_lanes, func, minimum=2)
    seed = _integer("seed", seed, func, minimum=0)
    try:
        lo, hi = (float(h) for h in hold)
    except (TypeError, ValueError):
        raise ParameterError(f"lane_sequence: hold = {hold!r} must be a pair (min, max) of times [s]") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise ParameterError(f"lane_sequence: hold = {hold!r} needs finite 0 < min <= max [s]")
    k_lo = max(1, math.ceil(lo / Ts - 1e-9))
    k_hi = math.floor(hi / Ts + 1e-9)
    if k_hi < k_lo:
        raise ParameterError(f"lane_sequence: hold = {hold!r} contains no multiple of Ts = {Ts!r} s")

    rng = np.random.default_rng(seed)
    index = np.zeros(n, dtype=int)
    changes = []
    k, i = 0, 0
    while True:
        k += int(rng.integers(k_lo, k_hi, endpoint=True))
        if k >= n:
            break
        if n_lanes == 2:
            i = 1 - i
        elif i == 0:
            i = 1
        elif i == n_lanes - 1:
            i -= 1
        else:
            i += 1 if rng.integers(0, 2) else -1
        index[k:] = i
        changes.append(k)
    time = np.arange(n) * Ts
    return LaneSequence(
        time=time, lane=lane_width * index, change_times=time[np.array(changes, dtype=int)], lane_width=lane_width
    )


def trim_start(seq_or_change_times, *, n_removed=2):
    """Start time [s] of the part of a record kept for fitting.

    [1]_ (section 5) removes the first two lane changes of every measurement
    because the vehicle was still accelerating to its speed.  We define the
    kept part to start halfway between change ``n_removed`` and change
    ``n_removed + 1`` (counting from 1), i.e. in the middle of the hold that
    follows the last removed change, so that the removed response has
    settled and the next step lies wholly inside the kept part.
    ``n_removed = 0`` keeps the whole record (returns 0).

    Parameters
    ----------
    seq_or_change_times : LaneSequence or array_like of float
        The sequence, or its increasing lane-change instants [s].
    n_removed : int, optional
        Number of initial lane changes removed, >= 0 (default 2, [1]_).

    Returns
    -------
    float
        ``(t[n_removed - 1] + t[n_removed]) / 2`` with 0-based change times
        ``t`` [s] (not rounded to a sample).

    Raises
    ------
    ParameterError
        ``n_removed`` negative or not an integer, change times not finite and
        increasing, or fewer than ``n_removed + 1`` changes.
    """
    func = "trim_start"
    n_removed = _integer("n_removed", n_removed, func, minimum=0)
    if isinstance(seq_or_change_times, LaneSequence):
        t = np.asarray(seq_or_change_times.change_times, float)
    else:
        try:
            t = np.asarray(seq_or_change_times, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ParameterError("trim_start: expected a LaneSequence or an array of change times [s]") from None
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0):
        raise ParameterError("trim_start: change times must be finite and strictly increasing")
    if n_removed == 0:
        return 0.0
    if t.size < n_removed + 1:
        raise ParameterError(
            f"trim_start: n_removed = {n_removed} needs at least {n_removed + 1} lane changes, got {t.size}"
        )
    return float(0.5 * (t[n_removed - 1] + t[n_removed]))
