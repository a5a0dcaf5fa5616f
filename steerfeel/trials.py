"""The experimental trials of Niu & Cole [1]_ (their Table 1) and their disturbances.

A :class:`Trial` carries the sample period, duration, analysis windows, the
trail ``d`` and the disturbances it excites.  Each disturbance is discrete
Gaussian white noise (std per sample) through the ZOH-discretised
disturbance filter, its output held over the sample; the same realisation
is used by every driver for the same seed, as in the experiment.

Filters (unit gain in the passband):

* ``H_fT(s) = w_T / (s + w_T)``, ``w_T = 2 pi 10`` rad/s, for the column
  torque disturbance ``T_d``;
* ``H_fr(s) = s^2/(s^2 + sqrt(2) w_l s + w_l^2) * w_h^2/(s^2 + sqrt(2) w_h s + w_h^2)``,
  ``w_l = 0.05`` rad/s, ``w_h = 1`` rad/s, for the target path ``r`` (the
  paper's band-pass with 40 dB/decade slopes, as two Butterworth pairs).

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from steerfeel.errors import ParameterError
from steerfeel.lifted import lifted_response
from steerfeel.plant import zoh

__all__ = [
    "DISTURBANCE_INPUTS",
    "RECORD_STD",
    "Disturbance",
    "Trial",
    "trial",
    "TRIALS",
    "W_T_DEFAULT",
    "W_R_DEFAULT",
    "torque_filter",
    "path_filter",
    "discrete_filter",
    "disturbance_seed_sequence",
]

OMEGA_T = 2.0 * math.pi * 10.0
"""Corner of the column-torque low-pass H_fT [rad/s] ([1]_ section 3.2)."""
OMEGA_L = 0.05
"""Lower corner of the target-path band-pass H_fr [rad/s] ([1]_ section 3.2)."""
OMEGA_H = 1.0
"""Upper corner of the target-path band-pass H_fr [rad/s] ([1]_ section 3.2)."""

W_T_DEFAULT = 16.0
"""Per-sample std of the white noise behind T_d in trial 1 [N m] (calibrated, docs/model.md)."""
W_R_DEFAULT = 17.0
"""Per-sample std of the white noise behind r in trials 2 and 3 [m] (calibrated, docs/model.md)."""

_NOISE_NAME = {"T_d": "w_T", "r": "w_r", "F_y": "w_F", "M_z": "w_M"}

DISTURBANCE_INPUTS = ("r", "T_d", "F_y", "M_z")
"""tuple of str: the plant inputs a trial's disturbances can drive (target path [m], column torque [N m],
lateral force [N], yaw moment [N m])."""

RECORD_STD = "record"
"""str: the ``std`` of a :class:`Disturbance` to be estimated from the recorded disturbance when fitting
(:meth:`steerfeel.Experiment.trial_for_record`); such a trial cannot be simulated."""


def torque_filter(omega_T=OMEGA_T):
    """Continuous H_fT as (num, den) polynomial coefficients (highest power first)."""
    return (omega_T,), (1.0, omega_T)


def path_filter(omega_l=OMEGA_L, omega_h=OMEGA_H):
    """Continuous H_fr as (num, den) coefficients: two Butterworth pairs."""
    s2 = math.sqrt(2.0)
    den = np.polymul([1.0, s2 * omega_l, omega_l**2], [1.0, s2 * omega_h, omega_h**2])
    return (omega_h**2, 0.0, 0.0), tuple(float(c) for c in den)


@functools.lru_cache(maxsize=64)
def discrete_filter(num, den, dt):
    """ZOH-discretised disturbance filter, states scaled to unit stationary variance.

    Parameters
    ----------
    num, den : tuple of float
        Continuous transfer function coefficients (strictly proper).
    dt : float
        Sample period [s].

    Returns
    -------
    tuple of ndarray
        ``(A, B, C)`` of ``x(k+1) = A x(k) + B w(k)``, ``d(k) = C x(k)``
        (read-only arrays; the ZOH of a strictly proper filter has no
        direct feedthrough).
    """
    num = np.atleast_1d(np.asarray(num, float))
    den = np.atleast_1d(np.asarray(den, float))
    n = len(den) - 1
    if len(num) > n:
        raise ParameterError("disturbance filters must be strictly proper")
    # companion realisation, then ZOH; the states are then rescaled (similarity
    # transform) to unit stationary variance, which conditions the Kalman problem.
    den = den / den[0]
    num = np.concatenate([np.zeros(n - len(num)), num]) / 1.0
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = num.reshape(1, n)
    Ad, Bd = zoh(A, B, dt)
    # scale states to unit stationary variance for unit input variance
    P = scipy.linalg.solve_discrete_lyapunov(Ad, Bd @ Bd.T)
    s = np.sqrt(np.clip(np.diag(P), 1e-300, None))
    T = np.diag(1.0 / s)
    Ad, Bd, C = T @ Ad @ np.diag(s), T @ Bd, C @ np.diag(s)
    for M in (Ad, Bd, C):
        M.setflags(write=False)
    return Ad, Bd, C


@dataclass(frozen=True)
class Disturbance:
    """One filtered-white-noise disturbance of a trial.

    Attributes
    ----------
    input : str
        Plant input it drives: ``"T_d"``, ``"r"``, ``"F_y"`` or ``"M_z"``.
    std : float or str
        Per-sample std of the white noise before the filter, in the unit of
        the input ([N m] for T_d and M_z, [m] for r, [N] for F_y), > 0; or
        :data:`RECORD_STD` (``"record"``): estimated from the recorded
        disturbance when fitting.
    num, den : tuple of float
        Continuous filter coefficients, highest power of s first; strictly
        proper (leading zeros of ``num`` are dropped) and stable (every root
        of ``den`` in the open left half plane).

    Raises
    ------
    ParameterError
        Unknown input, a std that is not a positive number or ``"record"``,
        or a filter that is not strictly proper or not stable.
    """

    input: str
    std: object
    num: tuple
    den: tuple

    def __post_init__(self):
        if self.input not in DISTURBANCE_INPUTS:
            raise ParameterError(f"disturbance input {self.input!r} is not one of {', '.join(DISTURBANCE_INPUTS)}")
        std = self.std
        if std != RECORD_STD:
            if (
                isinstance(std, bool)
                or not isinstance(std, (int, float, np.integer, np.floating))
                or not math.isfinite(std)
                or std <= 0
            ):
                raise ParameterError(
                    f"disturbance {self.input}: std must be a positive number or {RECORD_STD!r}, got {std!r}"
                )
            object.__setattr__(self, "std", float(std))
        num = _coefficients(self.num, f"disturbance {self.input}: num")
        den = _coefficients(self.den, f"disturbance {self.input}: den")
        while len(num) > 1 and num[0] == 0.0:
            num = num[1:]
        if den[0] == 0.0:
            raise ParameterError(f"disturbance {self.input}: the leading coefficient of den must not be 0")
        if not any(num):
            raise ParameterError(f"disturbance {self.input}: num is zero")
        if len(num) >= len(den):
            raise ParameterError(
                f"disturbance {self.input}: the filter is not strictly proper (num of degree "
                f"{len(num) - 1}, den of degree {len(den) - 1})"
            )
        poles = np.roots(den)
        if poles.size and not np.all(poles.real < 0.0):
            worst = poles[np.argmax(poles.real)]
            raise ParameterError(
                f"disturbance {self.input}: the filter is not stable (pole at "
                f"{complex(worst):.6g} rad/s; every root of den needs a negative real part)"
            )
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)

    @property
    def noise_name(self) -> str:
        """Name of the unit white noise in the internal model (``w_T``, ``w_r``...)."""
        return _NOISE_NAME[self.input]

    @property
    def from_record(self) -> bool:
        """True if the std is estimated from the recorded disturbance (``std = "record"``)."""
        return self.std == RECORD_STD

    def unit_rms(self, dt: float) -> float:
        """Stationary RMS of the ZOH-discretised filter's output for unit white noise per sample [-].

        The design RMS of the disturbance is ``std * unit_rms(dt)`` [unit of the input].
        """
        A, B, C = discrete_filter(self.num, self.den, float(dt))
        P = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
        return float(np.sqrt((C @ P @ C.T)[0, 0]))

    def bandwidth(self) -> tuple:
        """The -3 dB band of the continuous filter ``(f_low, f_high)`` [Hz].

        Where ``|H(j 2 pi f)|`` is at least its peak over ``sqrt(2)``;
        ``f_low = 0`` for a low-pass filter.
        """
        return _half_power_band(self.num, self.den)


def _coefficients(values, what):
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ParameterError(f"{what}: expected a list of numbers, got {values!r}") from None
    if not out:
        raise ParameterError(f"{what}: expected at least one coefficient")
    if not all(math.isfinite(v) for v in out):
        raise ParameterError(f"{what}: coefficients must be finite, got {list(out)!r}")
    return out


def _half_power_band(num, den):
    """``(f_low, f_high)`` [Hz] where the gain of num/den is within 3 dB of its peak."""
    import scipy.optimize

    roots = np.abs(np.concatenate([np.roots(den), np.roots(num) if len(num) > 1 else []]))
    roots = roots[roots > 0]
    lo = 1e-4 * (roots.min() if roots.size else 1.0)
    hi = 1e4 * (roots.max() if roots.size else 1.0)
    w = np.geomspace(lo, hi, 4000)

    def gain(x):
        s = 1j * np.asarray(x, float)
        return np.abs(np.polyval(num, s) / np.polyval(den, s))

    g = gain(w)
    k = int(np.argmax(g))
    if k == 0:  # the gain falls from 0 Hz: the peak is the DC gain (a low-pass)
        peak = abs(num[-1] / den[-1]) if den[-1] != 0 else g[0]
    else:  # refine the peak between the grid's neighbours
        res = scipy.optimize.minimize_scalar(
            lambda x: -float(gain(math.exp(x))),
            method="bounded",
            bounds=(math.log(w[k - 1]), math.log(w[min(k + 1, w.size - 1)])),
            options={"xatol": 1e-12},
        )
        peak = max(g[k], -res.fun)
    half = peak / math.sqrt(2.0)

    def crossing(i0, i1):
        return scipy.optimize.brentq(lambda x: float(gain(x)) - half, w[i0], w[i1], xtol=1e-12 * w[i1])

    below = np.flatnonzero(g[:k] < half)
    f_low = 0.0 if not below.size else crossing(below[-1], below[-1] + 1) / (2 * math.pi)
    above = np.flatnonzero(g[k:] < half)
    f_high = math.inf if not above.size else crossing(k + above[0] - 1, k + above[0]) / (2 * math.pi)
    return float(f_low), float(f_high)


def _windows():
    return {"discard": (0.0, 60.0), "identification": (60.0, 240.0), "validation": (240.0, 300.0)}


@dataclass(frozen=True)
class Trial:
    """A steering trial: timing, trail and disturbances.

    Attributes
    ----------
    number : int
        Trial number (1, 2, 3 as in [1]_ Table 1; 4 and 5 are the trial-3
        variants with a smaller and larger target-path std, [1]_ section 4.5).
    name : str
        Short description.
    d : float
        Mechanical trail [m] (0 in trials 1 and 2, 0.03 in trial 3).
    disturbances : tuple of Disturbance
        Excited disturbances (inputs not listed are zero).
    dt : float
        Sample period [s].  Noise stds are per sample, so their meaning
        depends on ``dt`` (spectral density std**2 dt).
    duration : float
        Record length [s].
    windows : dict
        ``discard``, ``identification``, ``validation`` as (start, end) [s]
        (0-60, 60-240, 240-300 s).  For a shorter ``duration`` the windows
        are cut at the end of the record, and dropped if they start after it.
    """

    number: int
    name: str
    d: float
    disturbances: tuple
    dt: float = 0.01
    duration: float = 300.0
    windows: dict = field(default_factory=_windows, hash=False, compare=False)

    def __post_init__(self):
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ParameterError(f"trial dt must be > 0, got {self.dt!r}")
        if self.duration < self.dt * 10:
            raise ParameterError(f"trial duration {self.duration!r} s is too short")
        # a shortened record keeps the windows that fit: cut at its end, dropped if they start after it
        windows = {}
        for name, (start, end) in dict(self.windows).items():
            if start < self.duration:
                windows[name] = (float(start), float(min(end, self.duration)))
        object.__setattr__(self, "windows", windows)

    @property
    def n_samples(self) -> int:
        """Number of samples in the record."""
        return int(round(self.duration / self.dt))

    def time(self) -> np.ndarray:
        """Sample times ``k dt`` [s]."""
        return np.arange(self.n_samples) * self.dt

    def std(self, input_name: str) -> float:
        """Per-sample white-noise std of one input (0 if not excited).

        Raises
        ------
        ParameterError
            The std is ``"record"`` (see :meth:`check_numeric_stds`).
        """
        for dist in self.disturbances:
            if dist.input == input_name:
                self.check_numeric_stds()
                return dist.std
        return 0.0

    @property
    def excited_inputs(self) -> tuple:
        """The inputs the trial's disturbances drive, in declaration order (``("T_d",)``...)."""
        return tuple(d.input for d in self.disturbances)

    def check_numeric_stds(self) -> None:
        """Refuse a trial whose disturbance stds are to be estimated from records (``std = "record"``).

        Raises
        ------
        ParameterError
            One line naming the trial and input: such a trial serves fitting
            only (simulation, cohorts, sweeps and sensitivity need numbers).
        """
        for dist in self.disturbances:
            if dist.from_record:
                raise ParameterError(
                    f"trial {self.number}: disturbance {dist.input} has std = {RECORD_STD!r}, which "
                    f"serves fitting only (estimated from a recorded disturbance); declare a number "
                    f"to simulate"
                )

    def with_stds(self, stds: dict) -> Trial:
        """Copy with some disturbances' per-sample stds replaced (``{input: std}``, SI units)."""
        unknown = sorted(set(stds) - set(self.excited_inputs))
        if unknown:
            raise ParameterError(f"trial {self.number}: does not excite {unknown[0]!r}")
        dists = tuple(
            dataclasses.replace(d, std=float(stds[d.input])) if d.input in stds else d for d in self.disturbances
        )
        return dataclasses.replace(self, disturbances=dists)

    def replace(self, **changes) -> Trial:
        """Copy with some fields changed (``dt``, ``duration``, ``d`` ...)."""
        return dataclasses.replace(self, **changes)

    def discrete_filters(self):
        """The ZOH-discretised filters of the excited disturbances.

        Returns
        -------
        list of dict
            ``input``, ``name`` (``w_T``...), ``std``, and ``A``, ``B``, ``C``.
        """
        self.check_numeric_stds()
        out = []
        for dist in self.disturbances:
            A, B, C = discrete_filter(tuple(dist.num), tuple(dist.den), self.dt)
            out.append({"input": dist.input, "name": dist.noise_name, "std": dist.std, "A": A, "B": B, "C": C})
        return out

    def design_rms(self) -> dict:
        """Stationary RMS of each excited disturbance (from its discrete filter).

        Returns
        -------
        dict of str to float
            Input name -> RMS, [N m] for T_d, [m] for r.
        """
        self.check_numeric_stds()
        return {d.input: float(d.std * d.unit_rms(self.dt)) for d in self.disturbances}

    def disturbance_signals(self, seed: int, *, n_samples: int | None = None) -> dict:
        """Realise the disturbances.

        Each filter starts from a draw of its stationary distribution (so the
        record is stationary from ``t = 0``) and is driven by seeded unit
        white noise scaled by the trial's std.  The stream depends only on
        ``seed`` and the input name, so trials 2-5 share one target-path
        history (scaled by their stds) and every driver sees the same
        histories.

        Parameters
        ----------
        seed : int
            User seed.
        n_samples : int, optional
            Record length in samples (default: the trial's).

        Returns
        -------
        dict of str to ndarray
            ``r`` [m], ``T_d`` [N m], ``F_y`` [N], ``M_z`` [N m] (zeros where
            not excited).
        """
        n = self.n_samples if n_samples is None else int(n_samples)
        out = {name: np.zeros(n) for name in ("r", "T_d", "F_y", "M_z")}
        for f in self.discrete_filters():
            rng = np.random.default_rng(disturbance_seed_sequence(seed, f["input"]))
            nx = f["A"].shape[0]
            x = rng.standard_normal(nx)  # states are scaled to unit stationary variance
            P = scipy.linalg.solve_discrete_lyapunov(f["A"], f["B"] @ f["B"].T)
            x = np.linalg.cholesky(P + 1e-15 * np.eye(nx)) @ x
            w = rng.standard_normal(n)
            y = lifted_response(f["A"], f["B"], f["C"], np.zeros((1, 1)), w, x0=x)[:, 0]
            out[f["input"]] = f["std"] * y
        return out


def disturbance_seed_sequence(seed: int, input_name: str) -> np.random.SeedSequence:
    """Seed sequence of one disturbance history: depends on seed and input only."""
    return np.random.SeedSequence([int(seed), 0, ("r", "T_d", "F_y", "M_z").index(input_name)])


def _make_trials():
    tq = torque_filter()
    pf = path_filter()
    t1 = Trial(1, "column torque disturbance, stationary target, trail 0", 0.0, (Disturbance("T_d", W_T_DEFAULT, *tq),))
    t2 = Trial(2, "random target path, trail 0", 0.0, (Disturbance("r", W_R_DEFAULT, *pf),))
    t3 = Trial(3, "random target path, trail d (torque feedback)", 0.03, (Disturbance("r", W_R_DEFAULT, *pf),))
    t4 = Trial(4, "trial 3 with target-path std x0.5", 0.03, (Disturbance("r", 0.5 * W_R_DEFAULT, *pf),))
    t5 = Trial(5, "trial 3 with target-path std x1.5", 0.03, (Disturbance("r", 1.5 * W_R_DEFAULT, *pf),))
    return {t.number: t for t in (t1, t2, t3, t4, t5)}


TRIALS = _make_trials()
"""dict of int to Trial: the paper's trials 1-3 and the trial-3 variants 4, 5."""


def trial(n: int, **changes) -> Trial:
    """The paper's trial ``n`` (1, 2, 3) or a trial-3 variant (4: r std x0.5, 5: x1.5).

    Parameters
    ----------
    n : int
        Trial number.
    **changes
        Fields to override (``dt``, ``duration``, ``d``...).
    """
    try:
        n = int(n)
        t = TRIALS[n]
    except (KeyError, ValueError, TypeError):
        raise ParameterError(f"unknown trial {n!r} (known: 1, 2, 3; 4, 5 are trial-3 variants)") from None
    return t.replace(**changes) if changes else t
