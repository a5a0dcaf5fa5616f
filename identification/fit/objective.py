"""The weighted prediction error of Niu & Cole [1]_ (eq. 3), over several trials.

For each trial the residual is

    eps_w = (1/H_n) (2 pi f_c / (s + 2 pi f_c))^2 (theta_sw_sim - theta_sw_exp),

where ``H_n = C/D`` is the noise model of the Box-Jenkins fit of the same
driver and trial (``prewhiten`` applies ``D/C``) and the second-order
low-pass is discretised by the bilinear transform prewarped at ``f_c``
(the experiment's cut-off of the trial, :attr:`steerfeel.Experiment.cutoff`:
in the paper's experiment 5 Hz in trial 1, 3 Hz in the target-path trials).  Both filters run from
the start of the record; the identification window is cut afterwards.  The
cost is the sum over trials of ``mean(eps_w**2)`` over the window divided by
that trial's Box-Jenkins innovation variance, so every trial counts in units
of its own irreducible noise.

An unstable closed loop gets the finite ``penalty`` (never NaN or inf).

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, section 4.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

import steerfeel as sf

# the engine owns the one penalty constant; PENALTY is its name here
from identification.engine.problem import DEFAULT_PENALTY as PENALTY  # noqa: F401
from steerfeel.contract import build_driver_model

__all__ = [
    "lowpass_coefficients",
    "TrialTarget",
    "PredictionError",
    "trial_for_record",
    "identification_window",
    "record_inputs",
]


def lowpass_coefficients(f_c: float, dt: float):
    """Second-order low-pass ``(w_c/(s + w_c))^2``, bilinear transform prewarped at ``f_c``.

    Parameters
    ----------
    f_c : float
        Cut-off frequency [Hz].
    dt : float
        Sample period [s].

    Returns
    -------
    tuple of ndarray
        ``(b, a)`` in powers of ``z^-1`` (for ``scipy.signal.lfilter``); the
        gain at ``f_c`` is exactly 1/2, the continuous filter's.
    """
    if not (0.0 < f_c < 0.5 / dt):
        raise sf.ParameterError(f"cut-off f_c = {f_c!r} Hz must lie in (0, Nyquist = {0.5 / dt:g} Hz)")
    k = 2.0 / dt
    w_a = k * math.tan(math.pi * f_c * dt)  # prewarped corner [rad/s]
    b1 = np.array([w_a, w_a]) / (k + w_a)
    a1 = np.array([1.0, (w_a - k) / (k + w_a)])
    return np.polymul(b1, b1), np.polymul(a1, a1)


def identification_window(record, name="identification"):
    """Sample indices ``(k0, k1)`` of a window of a record.

    ``name`` is a window of the record's metadata (``identification``,
    ``validation``...) or a ``(start, end)`` pair [s] from the record's start.
    """
    if isinstance(name, str):
        windows = record.metadata.get("windows") or {}
        if name not in windows:
            raise sf.DataError(f"{record.metadata.get('file', '<record>')}: no '{name}' window in the metadata")
        start, end = windows[name]
    else:
        start, end = name
    t = np.asarray(record.time) - record.time[0]
    k0 = int(np.searchsorted(t, start - 1e-6 * record.dt))
    k1 = int(np.searchsorted(t, end - 1e-6 * record.dt))
    return k0, k1


def trial_for_record(record, *, experiment=None):
    """The :class:`steerfeel.Trial` of a record in an experiment.

    The experiment's trial of the record's number, with the record's dt and
    length and any ``std = "record"`` estimated from it
    (:meth:`steerfeel.Experiment.trial_for_record`).  ``experiment``
    defaults to the one the record carries (else ``niu_cole_2024``); a
    record that disagrees with it raises :class:`steerfeel.DataError`.
    """
    exp = sf.resolve_experiment([record], experiment=experiment)
    return exp.trial_for_record(record)


def record_inputs(record, trial) -> dict:
    """The measured plant inputs of a record for the closed loop: ``r`` [m], ``T_d`` [N m], and ``F_y`` [N],
    ``M_z`` [N m] where the trial excites them (or the record has them)."""
    out = {"r": np.asarray(record.r, float), "T_d": np.asarray(record.T_d, float)}
    for name in ("F_y", "M_z"):
        if name in trial.excited_inputs and name not in record:
            raise sf.DataError(
                f"{record.metadata.get('file', '<record>')}: trial {trial.number} excites {name} but "
                f"the record has no {name!r} column"
            )
        if name in record:
            out[name] = np.asarray(record[name], float)
    return out


@dataclass(frozen=True)
class TrialTarget:
    """One trial's data and weighting for the prediction error.

    Attributes
    ----------
    trial : steerfeel.Trial
        Trial (number, dt, trail d, excited disturbances).
    r, T_d, theta_sw : ndarray
        Measured target path [m], torque disturbance [N m] and handwheel
        angle [rad] from the start of the record.
    window : tuple of int
        Identification window ``(k0, k1)`` in samples.
    noise_model : object or None
        Has ``prewhiten(x)`` applying ``D/C`` (a Box-Jenkins result); None
        for no prewhitening.
    innovation_variance : float
        The Box-Jenkins innovation variance of this trial [rad^2] (1 if
        no noise model).
    f_c : float
        Low-pass cut-off [Hz].
    F_y, M_z : ndarray or None
        Measured lateral-force [N] and yaw-moment [N m] disturbances, for
        trials that excite them (None: zero).
    """

    trial: object
    r: np.ndarray
    T_d: np.ndarray
    theta_sw: np.ndarray
    window: tuple
    noise_model: object = None
    innovation_variance: float = 1.0
    f_c: float = 3.0
    F_y: np.ndarray = None
    M_z: np.ndarray = None

    @classmethod
    def from_record(
        cls, record, *, noise_model=None, innovation_variance=None, f_c=None, window="identification", experiment=None
    ):
        """Build from a :class:`steerfeel.io.TrialData` record.

        The trial and the default cut-off come from ``experiment`` (default:
        the record's own, else ``niu_cole_2024``).
        """
        exp = sf.resolve_experiment([record], experiment=experiment)
        trial = exp.trial_for_record(record)
        if innovation_variance is None:
            innovation_variance = getattr(noise_model, "noise_variance", 1.0) if noise_model is not None else 1.0
        inputs = record_inputs(record, trial)
        return cls(
            trial=trial,
            r=inputs["r"],
            T_d=inputs["T_d"],
            theta_sw=np.asarray(record.theta_sw, float),
            window=identification_window(record, window),
            noise_model=noise_model,
            innovation_variance=float(innovation_variance),
            f_c=exp.cutoff[trial.number] if f_c is None else float(f_c),
            F_y=inputs.get("F_y"),
            M_z=inputs.get("M_z"),
        )

    def inputs(self) -> dict:
        """The measured plant inputs as a dict for :meth:`steerfeel.DriverModel.response`."""
        out = {"r": self.r, "T_d": self.T_d}
        if self.F_y is not None:
            out["F_y"] = self.F_y
        if self.M_z is not None:
            out["M_z"] = self.M_z
        return out

    def weight(self, x):
        """Apply the weighting filters to a full-length signal and cut the window."""
        b, a = lowpass_coefficients(self.f_c, self.trial.dt)
        y = scipy.signal.lfilter(b, a, x)
        if self.noise_model is not None:
            y = self.noise_model.prewhiten(y)
        k0, k1 = self.window
        return y[k0:k1]

    def residual(self, sim):
        """The weighted residual of a noise-free prediction, divided by ``sqrt(n_window * innovation variance)``.

        Parameters
        ----------
        sim : array_like, shape (N,)
            Predicted theta_sw [rad] from the record's start, ``N`` at least
            the window's end (the weighting filters are causal, so a
            prediction that stops there gives the same residual).

        Returns
        -------
        ndarray, shape (n_window,)
            The weighted residual [-]; its sum of squares is this trial's
            share of the cost.
        """
        sim = np.asarray(sim, float)
        if len(sim) < self.window[1] or len(sim) > len(self.theta_sw):
            raise sf.ParameterError(
                f"trial {self.trial.number}: prediction of {len(sim)} samples, needs {self.window[1]} to "
                f"{len(self.theta_sw)} (the window's end to the record's)"
            )
        eps = self.weight(sim - self.theta_sw[: len(sim)])
        return eps / math.sqrt(len(eps) * self.innovation_variance)


class PredictionError:
    """Weighted prediction-error cost over trials as a function of some parameters.

    Parameters
    ----------
    targets : sequence of TrialTarget
        The trials.
    base : DriverParams
        Values of every parameter not being fitted.
    model : str, optional
        The registered driver model to build per trial
        (:data:`steerfeel.contract.DRIVER_MODELS`, built from
        ``(params, trial)``; default ``"lqg"``, :class:`steerfeel.DriverModel`).
    penalty : float or None
        Cost of an unstable closed loop (finite).  ``None`` (default):
        calling the objective on an unstable loop raises
        :class:`steerfeel.UnstableClosedLoop`, which the optimiser's
        :class:`identification.engine.problem.Problem` turns into its own finite
        penalty (:data:`identification.engine.problem.DEFAULT_PENALTY`, the
        toolkit's one penalty constant) and counts.

    Notes
    -----
    Callable on a dict of physical parameter values (``cost = obj(values)``);
    picklable, so it can be shipped to worker processes.
    """

    def __init__(self, targets, *, base, penalty=None, model: str = "lqg"):
        self.targets = tuple(targets)
        self.base = base
        self.penalty = None if penalty is None else float(penalty)
        self.model = model

    def params(self, values) -> sf.DriverParams:
        """The full parameter set for some free values."""
        return self.base.replace(**values) if values else self.base

    def simulate(self, params):
        """Noise-free theta_sw per trial (list of arrays), or None if any loop is unstable."""
        out = []
        for tg in self.targets:
            model = build_driver_model(getattr(self, "model", "lqg"), params, tg.trial)
            if not model.is_stable:
                return None
            out.append(model.predict(**tg.inputs(), outputs=("theta_sw",))["theta_sw"])
        return out

    def residuals(self, values):
        """Weighted residuals per trial, each divided by sqrt(n_window * innovation variance).

        The cost is the sum of squares of the concatenation.  Returns None
        for an unstable closed loop.
        """
        try:
            params = self.params(values)
            sims = self.simulate(params)
        except (sf.SteerfeelError, ArithmeticError):
            return None
        if sims is None:
            return None
        return [tg.residual(sim) for tg, sim in zip(self.targets, sims)]

    def __call__(self, values) -> float:
        res = self.residuals(values)
        cost = float("nan") if res is None else float(sum(np.dot(e, e) for e in res))
        if math.isfinite(cost):
            return cost
        if self.penalty is None:
            raise sf.UnstableClosedLoop("closed loop unstable (or non-finite cost) in one of the trials")
        return self.penalty
