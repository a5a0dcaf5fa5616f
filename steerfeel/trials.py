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

from .errors import ParameterError
from .lifted import lifted_response
from .plant import zoh

__all__ = [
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
    std : float
        Per-sample std of the white noise before the unit-gain filter, in the
        unit of the input ([N m] for T_d, [m] for r).
    num, den : tuple of float
        Continuous filter coefficients.
    """

    input: str
    std: float
    num: tuple
    den: tuple

    @property
    def noise_name(self) -> str:
        """Name of the unit white noise in the internal model (``w_T``, ``w_r``...)."""
        return _NOISE_NAME[self.input]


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
        """Per-sample white-noise std of one input (0 if not excited)."""
        for dist in self.disturbances:
            if dist.input == input_name:
                return dist.std
        return 0.0

    def replace(self, **changes) -> "Trial":
        """Copy with some fields changed (``dt``, ``duration``, ``d`` ...)."""
        return dataclasses.replace(self, **changes)

    def discrete_filters(self):
        """The ZOH-discretised filters of the excited disturbances.

        Returns
        -------
        list of dict
            ``input``, ``name`` (``w_T``...), ``std``, and ``A``, ``B``, ``C``.
        """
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
        out = {}
        for f in self.discrete_filters():
            P = scipy.linalg.solve_discrete_lyapunov(f["A"], f["B"] @ f["B"].T)
            out[f["input"]] = float(f["std"] * np.sqrt(f["C"] @ P @ f["C"].T)[0, 0])
        return out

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
    t1 = Trial(1, "column torque disturbance, stationary target, trail 0", 0.0,
               (Disturbance("T_d", W_T_DEFAULT, *tq),))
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
