"""Frequency-domain views of the closed driver-steering-vehicle loop.

Everything here is computed from the discrete closed loop that
:class:`steerfeel.DriverModel` builds (``closed_loop()``, named signals); no
second model is written.  A transfer is evaluated exactly, as the discrete
system at ``z = exp(j omega dt)``, ``omega`` [rad/s] up to the Nyquist
frequency ``pi/dt`` (Schur form of ``A`` once, then an ``O(n^2)`` triangular
solve per frequency, [4]_).

* :func:`closed_loop_response`: ``theta_sw/r`` [rad/m] and ``theta_sw/T_d``
  [rad/(N m)] of the closed loop (other outputs on request).
* :func:`open_visual_loop`: the closed loop with the driver's visual input(s)
  cut: the signal that enters the visual delay line of channel ``e`` (and/or
  ``psi``) becomes an external input ``e_in`` (``psi_in``).  The cut is
  exact in the discrete model: that delay line's first tap is the plant
  output of the previous sample, ``s_1(k+1) = e(k)``, and nothing else.
* :func:`driver_response`: the driver alone, from the perceived path error
  ``e`` and heading ``psi`` (before the visual delay) to the handwheel angle
  ``theta_sw`` and the muscle command ``u``, with both visual loops cut (the
  loop opened at the vehicle's visual outputs).
* :func:`path_loop_margins`: gain crossover and phase margin of the
  path-following loop, cut at the driver's lateral-error input.

Why those cuts.  A break point must be a *discrete* signal for the loop
transfer to be a discrete transfer function: the plant is the ZOH of the
whole continuous plant (muscle, arms, handwheel, column, vehicle), so the
handwheel angle and the front-wheel steer angle are internal continuous
signals of one ZOH block (the handwheel angle is moreover a mechanical
state coupled both ways to arms and column).  Breaking there would need a
re-discretised, different model.  The visual channels are sampled signals
of the model, and the target path ``r`` enters the loop only through the
lateral-error channel (``e = y - r``), so the loop cut there is exactly the
path-following loop: with ``L(z)`` the loop transfer at that cut,
``e/r = -1/(1 + L)`` and ``y/r = L/(1 + L)`` (tests check both identities).

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
.. [2] D. T. McRuer and H. R. Jex, "A review of quasi-linear pilot models",
   IEEE Trans. Human Factors in Electronics HFE-8(3), 231-249, 1967.
   doi:10.1109/THFE.1967.234304 (crossover model, crossover frequency and
   phase margin of the closed human-machine loop).
.. [3] S. Skogestad and I. Postlethwaite, *Multivariable Feedback Control:
   Analysis and Design*, 2nd ed., Wiley, 2005, section 2.4 (gain and phase
   margins, ``PM = angle L(j w_c) + pi``; loop broken at one signal).
.. [4] G. H. Golub and C. F. Van Loan, *Matrix Computations*, 4th ed., Johns
   Hopkins University Press, 2013, sections 7.4-7.6 (real and complex Schur
   forms; evaluating ``(zI - A)^-1`` for many shifts ``z``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import control
import numpy as np
import scipy.linalg
import scipy.optimize

from steerfeel.driver import CLOSED_LOOP_INPUTS, CLOSED_LOOP_OUTPUTS, DriverModel
from steerfeel.errors import ParameterError, UnstableClosedLoop
from steerfeel.signals import SIGNAL_UNITS

__all__ = [
    "FrequencyResponse",
    "FrequencyBand",
    "BandValues",
    "LoopMargins",
    "VISUAL_CHANNELS",
    "closed_loop_response",
    "driver_response",
    "open_visual_loop",
    "path_loop_margins",
    "loop_transfer",
    "evaluate_ss",
    "frequency_grid",
    "transfer_unit",
]

VISUAL_CHANNELS = ("e", "psi")
"""tuple of str: the driver's visual channels, the loop cuts of :func:`open_visual_loop`."""

_UNIT_LIKE = 1e-7  # |pole| above 1 + this counts as outside the unit circle (a double root at 1 splits ~1e-8)


# --------------------------------------------------------------------------- containers


def transfer_unit(output: str, input: str) -> str:
    """Unit of the transfer ``output/input``, e.g. ``rad/m`` for ``theta_sw/r``.

    ``e_in``, ``psi_in`` (the cut visual inputs) have the units of ``e``, ``psi``.
    """
    uo = SIGNAL_UNITS.get(output, "?")
    ui = SIGNAL_UNITS.get(input[:-3] if input.endswith("_in") else input, "?")
    if uo == ui:
        return "-"
    return f"{uo}/({ui})" if " " in ui else f"{uo}/{ui}"


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """Complex frequency responses of one discrete system on a frequency grid.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Angular frequencies [rad/s].
    outputs, inputs : tuple of str
        Signal names; ``values[i, j]`` is ``outputs[i]/inputs[j]``.
    values : ndarray of complex, shape (n_outputs, n_inputs, n)
        ``G(exp(j omega dt))`` [unit of output / unit of input].
    dt : float
        Sample period of the discrete system [s].
    system : str
        What was evaluated (one line).
    trial : int or None
        Trial number, where the system belongs to one.
    n_unstable_poles : int
        Poles of the evaluated system outside the unit circle (0 for a
        stable closed loop; an open loop may have some, then its response
        is the formal evaluation of the transfer function, not a
        steady-state response).

    Notes
    -----
    Index with ``"output/input"``: ``resp["theta_sw/r"]`` is the complex
    array; :meth:`magnitude` and :meth:`phase` give ``|G|`` [unit] and the
    phase [rad], unwrapped along ``omega``.
    """

    omega: np.ndarray
    outputs: tuple
    inputs: tuple
    values: np.ndarray
    dt: float
    system: str = ""
    trial: int | None = None
    n_unstable_poles: int = 0

    def keys(self) -> tuple:
        """Every ``"output/input"`` key, outputs major."""
        return tuple(f"{o}/{i}" for o in self.outputs for i in self.inputs)

    def _index(self, key):
        if isinstance(key, tuple) and len(key) == 2:
            out, inp = key
        else:
            out, sep, inp = str(key).partition("/")
            if not sep:
                raise ParameterError(f"frequency response key must be 'output/input', got {key!r}")
        if out not in self.outputs or inp not in self.inputs:
            raise ParameterError(f"no transfer '{out}/{inp}' (available: {', '.join(self.keys())})")
        return self.outputs.index(out), self.inputs.index(inp)

    def __getitem__(self, key) -> np.ndarray:
        i, j = self._index(key)
        return self.values[i, j]

    def __contains__(self, key) -> bool:
        try:
            self._index(key)
        except ParameterError:
            return False
        return True

    def magnitude(self, key) -> np.ndarray:
        """``|G|`` [unit of output / unit of input]."""
        return np.abs(self[key])

    def phase(self, key, *, unwrap: bool = True) -> np.ndarray:
        """Phase of ``G`` [rad], unwrapped along ``omega`` from its first point (default)."""
        ph = np.angle(self[key])
        return np.unwrap(ph) if unwrap else ph

    def unit(self, key) -> str:
        """Unit of one transfer (``transfer_unit``)."""
        i, j = self._index(key)
        return transfer_unit(self.outputs[i], self.inputs[j])

    def to_dict(self) -> dict:
        """JSON-serialisable dict (``real`` and ``imag`` lists per key)."""
        return {
            "omega": self.omega.tolist(),
            "outputs": list(self.outputs),
            "inputs": list(self.inputs),
            "real": self.values.real.tolist(),
            "imag": self.values.imag.tolist(),
            "dt": self.dt,
            "system": self.system,
            "trial": self.trial,
            "n_unstable_poles": self.n_unstable_poles,
        }

    @classmethod
    def from_dict(cls, d) -> FrequencyResponse:
        """Inverse of :meth:`to_dict`."""
        values = np.asarray(d["real"], float) + 1j * np.asarray(d["imag"], float)
        return cls(
            omega=np.asarray(d["omega"], float),
            outputs=tuple(d["outputs"]),
            inputs=tuple(d["inputs"]),
            values=values,
            dt=float(d["dt"]),
            system=d.get("system", ""),
            trial=d.get("trial"),
            n_unstable_poles=int(d.get("n_unstable_poles", 0)),
        )


class BandValues(NamedTuple):
    """Median, lower and upper bound of one quantity per frequency."""

    median: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True, eq=False)
class FrequencyBand:
    """Uncertainty band of frequency responses (built by ``identification.studies.frequency``).

    Attributes
    ----------
    nominal : FrequencyResponse
        The response at the estimate.
    magnitude : dict of str to BandValues
        Per key ``"output/input"``: median, lower, upper ``|G|`` [unit].
    phase : dict of str to BandValues
        Per key: median, lower, upper phase [rad], continuous with the
        unwrapped nominal phase.
    level : float
        Coverage of ``[lower, upper]`` (0.95: a 95 % band).
    method : str
        ``"delta"`` or ``"monte_carlo"`` (see ``identification.studies.frequency``).
    n_draws : int
        Monte Carlo draws (0 for the delta method).
    n_unstable : int
        Draws whose closed loop is unstable (or whose Riccati equation has
        no solution): left out of the statistics.
    n_invalid : int
        Draws outside the parameter domain (e.g. ``k_r < 0``): left out.
    seed : int or None
        Seed of the draws.
    names : tuple of str
        Parameters whose uncertainty the band carries.
    notes : tuple of str
        Caveats (one line each), e.g. parameters held fixed for lack of a
        standard error, or a linearisation warning.
    """

    nominal: FrequencyResponse
    magnitude: dict
    phase: dict
    level: float
    method: str
    n_draws: int = 0
    n_unstable: int = 0
    n_invalid: int = 0
    seed: int | None = None
    names: tuple = ()
    notes: tuple = field(default_factory=tuple)

    @property
    def omega(self) -> np.ndarray:
        """Angular frequencies [rad/s]."""
        return self.nominal.omega

    @property
    def trial(self):
        """Trial number of the nominal response."""
        return self.nominal.trial

    def keys(self) -> tuple:
        """The keys ``"output/input"`` the band covers."""
        return tuple(self.magnitude)

    @property
    def unstable_share(self) -> float:
        """Share of the draws left out as unstable (nan for the delta method)."""
        return self.n_unstable / self.n_draws if self.n_draws else float("nan")

    def to_dict(self) -> dict:
        """JSON-serialisable dict."""

        def bv(b):
            return {"median": b.median.tolist(), "lower": b.lower.tolist(), "upper": b.upper.tolist()}

        return {
            "nominal": self.nominal.to_dict(),
            "magnitude": {k: bv(v) for k, v in self.magnitude.items()},
            "phase": {k: bv(v) for k, v in self.phase.items()},
            "level": self.level,
            "method": self.method,
            "n_draws": self.n_draws,
            "n_unstable": self.n_unstable,
            "n_invalid": self.n_invalid,
            "seed": self.seed,
            "names": list(self.names),
            "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, d) -> FrequencyBand:
        """Inverse of :meth:`to_dict`."""

        def bv(x):
            return BandValues(*(np.asarray(x[k], float) for k in ("median", "lower", "upper")))

        return cls(
            nominal=FrequencyResponse.from_dict(d["nominal"]),
            magnitude={k: bv(v) for k, v in d["magnitude"].items()},
            phase={k: bv(v) for k, v in d["phase"].items()},
            level=float(d["level"]),
            method=d["method"],
            n_draws=int(d.get("n_draws", 0)),
            n_unstable=int(d.get("n_unstable", 0)),
            n_invalid=int(d.get("n_invalid", 0)),
            seed=d.get("seed"),
            names=tuple(d.get("names", ())),
            notes=tuple(d.get("notes", ())),
        )


@dataclass(frozen=True)
class LoopMargins:
    """Crossover and margins of the path-following loop (:func:`path_loop_margins`).

    Attributes
    ----------
    crossover_frequency : float or None
        The principal gain crossover ``|L| = 1`` [rad/s]: the highest one
        in the searched band, where the loop gain falls below 1 for good
        (the crossover of McRuer's crossover model [2]_).  None when there
        is none; ``reason`` says why.
    phase_margin : float or None
        ``angle L + pi`` at that crossover, wrapped to ``[-pi, pi)`` [rad]
        (python-control's convention).
    reason : str
        ``""`` when a crossover was found, else one line.
    crossovers : tuple of float
        Every gain crossover in the band, ascending [rad/s] (trials 2-5
        have extra ones near 0.01-0.04 rad/s, where the target-path filter
        of the internal model makes a notch in ``|L|``).
    phase_margins : tuple of float
        Phase margin at each of ``crossovers`` [rad].
    gain_margin : float or None
        ``1/|L|`` at the phase crossover (``angle L = -pi``) nearest to
        gain 1 in log terms [-] (inf when ``L`` never crosses ``-pi`` with
        a non-zero gain; None when no loop could be formed); python-control's
        value on the interpolated frequency response, not refined.
    phase_crossover_frequency : float or None
        Frequency of that phase crossover [rad/s].
    stability_margin : float or None
        ``min |1 + L|`` over the band [-]: distance of the Nyquist curve to
        -1, ``1/max|S|``.
    stability_margin_frequency : float or None
        Where that minimum is [rad/s].
    omega_range : tuple of float
        The searched band ``(omega_min, omega_max)`` [rad/s].
    closed_loop_stable : bool
        Whether the closed loop is stable (margins of an unstable loop are
        reported, but do not mean robustness).
    n_unstable_open_loop_poles : int
        Poles of ``L`` outside the unit circle (the Nyquist criterion needs
        that many encirclements of -1).
    n_integrators : int
        Poles of ``L`` on the unit circle at ``z = 1`` (the vehicle's
        lateral-position integrator: 1).
    cut : str
        Where the loop is broken (one line).
    """

    crossover_frequency: float | None
    phase_margin: float | None
    reason: str
    crossovers: tuple = ()
    phase_margins: tuple = ()
    gain_margin: float | None = None
    phase_crossover_frequency: float | None = None
    stability_margin: float | None = None
    stability_margin_frequency: float | None = None
    omega_range: tuple = ()
    closed_loop_stable: bool = False
    n_unstable_open_loop_poles: int = 0
    n_integrators: int = 0
    cut: str = ""

    @property
    def found(self) -> bool:
        """Whether a crossover was found."""
        return self.crossover_frequency is not None

    def to_dict(self) -> dict:
        """JSON-serialisable dict."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


# --------------------------------------------------------------------------- evaluation


def frequency_grid(trial, *, n: int = 200, omega_min: float = 0.01, omega_max: float | None = None) -> np.ndarray:
    """Log-spaced angular frequencies up to just below the Nyquist frequency.

    Parameters
    ----------
    trial : Trial
        Supplies ``dt``.
    n : int
        Number of points.
    omega_min : float
        Lowest frequency [rad/s].
    omega_max : float, optional
        Highest frequency [rad/s] (default ``0.999 pi/dt``).

    Returns
    -------
    ndarray
        Frequencies [rad/s].
    """
    top = 0.999 * math.pi / trial.dt if omega_max is None else float(omega_max)
    if not 0.0 < omega_min < top:
        raise ParameterError(f"frequency grid: need 0 < omega_min < omega_max, got {omega_min!r}, {top!r}")
    return np.geomspace(float(omega_min), top, int(n))


def _check_omega(omega, dt) -> np.ndarray:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or w.size == 0:
        raise ParameterError("omega must be a non-empty 1-D array of frequencies [rad/s]")
    if not np.all(np.isfinite(w)):
        raise ParameterError("omega must be finite")
    nyq = math.pi / dt
    if np.any(w <= 0.0) or np.any(w > nyq * (1 + 1e-12)):
        raise ParameterError(f"omega must lie in (0, pi/dt] = (0, {nyq:.6g}] rad/s, got [{w.min():.6g}, {w.max():.6g}]")
    return w


def evaluate_ss(A, B, C, D, omega, dt) -> np.ndarray:
    """Frequency response of a discrete state-space system, ``C (zI - A)^-1 B + D``.

    Evaluated at ``z = exp(j omega dt)`` through the Schur form ``A = Z T
    Z^H`` ([4]_ sections 7.4-7.6; real Schur form made complex triangular
    by ``scipy.linalg.rsf2csf``): one ``O(n^3)`` factorisation, then a back
    substitution with the triangular ``zI - T``, ``O(n^2)`` per frequency
    and input, vectorised over the frequencies.  Backward stable; defective
    (e.g. nilpotent delay-line) blocks are no problem.

    Parameters
    ----------
    A, B, C, D : array_like
        Shapes (n, n), (n, m), (p, n), (p, m).
    omega : array_like
        Angular frequencies [rad/s].
    dt : float
        Sample period [s].

    Returns
    -------
    ndarray of complex, shape (p, m, len(omega))
    """
    return _Evaluator(A, B, C, D, dt)(omega)


class _Evaluator:
    """Schur factorisation of a discrete system, kept for repeated evaluations."""

    def __init__(self, A, B, C, D, dt):
        A = np.asarray(A, float)
        self.B = np.asarray(B, float)
        self.C = np.asarray(C, float)
        self.D = np.asarray(D, float)
        self.dt = float(dt)
        self.n = A.shape[0]
        if self.n:
            T, Z = scipy.linalg.schur(A, output="real")
            self.T, Z = scipy.linalg.rsf2csf(T, Z)
            self.Bt = Z.conj().T @ self.B
            self.Ct = self.C @ Z

    def __call__(self, omega) -> np.ndarray:
        z = np.exp(1j * np.atleast_1d(np.asarray(omega, float)) * self.dt)
        n, m = self.B.shape
        out = np.repeat(self.D[:, :, None].astype(complex), z.size, axis=2)
        if n == 0 or z.size == 0:
            return out
        T = self.T
        X = np.zeros((n, m, z.size), dtype=complex)
        for i in range(n - 1, -1, -1):
            acc = np.repeat(self.Bt[i][:, None], z.size, axis=1)
            if i + 1 < n:
                acc += np.tensordot(T[i, i + 1 :], X[i + 1 :], axes=(0, 0))
            X[i] = acc / (z - T[i, i])
        return out + np.tensordot(self.Ct, X, axes=(1, 0))


def _response(A, B, C, D, omega, trial, *, outputs, inputs, system, n_unstable_poles) -> FrequencyResponse:
    """The :class:`FrequencyResponse` of the state-space model ``(A, B, C, D)`` of ``trial`` at ``omega`` [rad/s].

    ``B``, ``C``, ``D`` are those of the ``inputs`` and ``outputs`` alone;
    ``system`` and ``n_unstable_poles`` describe the model.
    """
    return FrequencyResponse(
        omega=omega,
        outputs=outputs,
        inputs=inputs,
        values=evaluate_ss(A, B, C, D, omega, trial.dt),
        dt=trial.dt,
        system=system,
        trial=trial.number,
        n_unstable_poles=n_unstable_poles,
    )


def _model(params, trial, model):
    if model is not None:
        if model.params != params or model.trial != trial:
            raise ParameterError("model= was built for other parameters or another trial")
        return model
    return DriverModel(params, trial)


def _require_built(model):
    if model.status == "riccati_failed":
        raise UnstableClosedLoop(f"trial {model.trial.number}: {model.reason}", model.spectral_radius)


def _n_unstable(A) -> int:
    if A.shape[0] == 0:
        return 0
    return int(np.sum(np.abs(scipy.linalg.eigvals(A, check_finite=False)) > 1.0 + _UNIT_LIKE))


def _names(values, known, what):
    if isinstance(values, str):
        values = (values,)
    values = tuple(values)
    for v in values:
        if v not in known:
            raise ParameterError(f"unknown {what} '{v}' (known: {', '.join(known)})")
    if not values:
        raise ParameterError(f"no {what} given")
    return values


def closed_loop_response(
    params, trial, *, omega, outputs=("theta_sw",), inputs=("r", "T_d"), model: DriverModel | None = None
) -> FrequencyResponse:
    """Frequency responses of the closed loop: ``theta_sw/r`` and ``theta_sw/T_d``.

    The discrete closed loop of :meth:`steerfeel.DriverModel.closed_loop`
    evaluated at ``z = exp(j omega dt)``.  At a frequency ``omega`` a
    stationary input ``cos(omega t)`` sampled at ``dt`` gives the output
    ``|G| cos(omega t + angle G)`` at the sample times.

    Parameters
    ----------
    params : DriverParams
        Model parameters.
    trial : Trial
        Trial (sample period, trail, internal model).
    omega : array_like
        Angular frequencies, ``0 < omega <= pi/dt`` [rad/s].
    outputs : sequence of str
        Closed-loop outputs (default ``theta_sw``; any of
        ``steerfeel.CLOSED_LOOP_OUTPUTS``).
    inputs : sequence of str
        Closed-loop inputs (default ``r`` [m] and ``T_d`` [N m]; any of
        ``steerfeel.CLOSED_LOOP_INPUTS``).
    model : DriverModel, optional
        The already built closed loop of ``params`` and ``trial``.

    Returns
    -------
    FrequencyResponse
        Keys ``"theta_sw/r"`` [rad/m] and ``"theta_sw/T_d"`` [rad/(N m)] by
        default.

    Raises
    ------
    UnstableClosedLoop
        If the closed loop is unstable (its response to a sinusoid grows
        without bound) or a Riccati equation has no stabilising solution.
    ParameterError
        For an unknown signal name or a frequency outside ``(0, pi/dt]``.
    """
    model = _model(params, trial, model)
    _require_built(model)
    if not model.is_stable:
        raise UnstableClosedLoop(f"trial {trial.number}: {model.reason}", model.spectral_radius)
    outputs = _names(outputs, CLOSED_LOOP_OUTPUTS, "output")
    inputs = _names(inputs, CLOSED_LOOP_INPUTS, "input")
    w = _check_omega(omega, trial.dt)
    A, B, C, D = model.matrices()
    rows = [CLOSED_LOOP_OUTPUTS.index(o) for o in outputs]
    cols = [CLOSED_LOOP_INPUTS.index(i) for i in inputs]
    B, C, D = B[:, cols], C[rows], D[np.ix_(rows, cols)]
    return _response(A, B, C, D, w, trial, outputs=outputs, inputs=inputs, system="closed loop", n_unstable_poles=0)


def open_visual_loop(
    params, trial, *, channels=VISUAL_CHANNELS, model: DriverModel | None = None
) -> control.StateSpace:
    """The closed loop with the driver's visual input(s) cut.

    For each channel ``c`` in ``channels`` (``e``, ``psi``) the first tap of
    its visual delay line, ``s_1(k+1) = c(k)``, is fed by a new external
    input ``c_in`` instead of the plant output ``c``; everything else (the
    other visual channel if not cut, the muscle-spindle channel, the reflex,
    the Kalman filter with efference copy, the LQR, the whole plant) is
    unchanged.  Closing ``c_in = c`` again gives back
    :meth:`steerfeel.DriverModel.closed_loop` exactly.

    Parameters
    ----------
    params : DriverParams
    trial : Trial
    channels : sequence of str
        Visual channels to cut (default both).
    model : DriverModel, optional
        The already built closed loop of ``params`` and ``trial``.

    Returns
    -------
    control.StateSpace
        Discrete at ``trial.dt``; inputs ``c_in`` per cut channel (unit of
        ``c``) followed by ``steerfeel.CLOSED_LOOP_INPUTS``; outputs
        ``steerfeel.CLOSED_LOOP_OUTPUTS``.  The target path ``r`` then
        reaches only the output ``e = y - r`` (its feedthrough), not the
        states.

    Raises
    ------
    UnstableClosedLoop
        If a Riccati equation has no stabilising solution (no driver).
    """
    model = _model(params, trial, model)
    _require_built(model)
    channels = _names(channels, VISUAL_CHANNELS, "visual channel")
    if len(set(channels)) != len(channels):
        raise ParameterError(f"visual channels repeated: {channels}")
    sys = model.closed_loop()
    A, B, C, D = (np.array(M, dtype=float) for M in model.matrices())
    states = list(sys.state_labels)
    n = A.shape[0]
    Bin = np.zeros((n, len(channels)))
    for j, c in enumerate(channels):
        tap = states.index(f"tap.{c}[1]")
        row = CLOSED_LOOP_OUTPUTS.index(c)
        # the cut is exact only if the first tap is the plant output itself
        if not (np.array_equal(A[tap], C[row]) and np.array_equal(B[tap], D[row])):
            raise RuntimeError(f"closed-loop structure changed: tap.{c}[1] is not fed by output '{c}' alone")
        A[tap] = 0.0
        B[tap] = 0.0
        Bin[tap, j] = 1.0
    Dfull = np.hstack([np.zeros((C.shape[0], len(channels))), D])
    return control.ss(
        A,
        np.hstack([Bin, B]),
        C,
        Dfull,
        trial.dt,
        inputs=[f"{c}_in" for c in channels] + list(CLOSED_LOOP_INPUTS),
        outputs=list(CLOSED_LOOP_OUTPUTS),
        states=states,
        name="open_visual_loop",
    )


def driver_response(
    params, trial, *, omega, outputs=("theta_sw", "u"), model: DriverModel | None = None
) -> FrequencyResponse:
    """Frequency response of the driver alone, from perceived path error and heading.

    The transfer from the driver's visual inputs -- the path error
    ``e = y - r`` [m] and the heading ``psi`` [rad] as they enter the
    visual delay line (i.e. before the delay ``tau_vi`` and before the
    measurement noise) -- to the handwheel angle ``theta_sw`` [rad] and
    the muscle command ``u`` [N m], with both visual loops cut
    (:func:`open_visual_loop` with ``channels=("e", "psi")``: the loop
    opened at the vehicle's visual outputs).

    "The driver" is then the whole human side: visual delay, Kalman filter
    with efference copy, LQR, stretch reflex with its delay, muscle
    activation, Hill muscle, arms, all closed through the muscle-spindle
    channel and the handwheel/column mechanics.  ``theta_sw/e`` is the
    driver's steering response to a perceived lateral error; ``u/e`` is the
    central (neural) part.  The vehicle's lateral position and heading no
    longer feed back.  With a trail ``d > 0`` (trials 3-5) the front tyre
    force still acts on the column (steering torque feedback), so the
    vehicle's lateral and yaw-rate dynamics stay in this response: they are
    what the hands feel; with ``d = 0`` the vehicle drops out entirely.

    Parameters
    ----------
    params : DriverParams
    trial : Trial
    omega : array_like
        Angular frequencies, ``0 < omega <= pi/dt`` [rad/s].
    outputs : sequence of str
        Outputs (default ``theta_sw`` and ``u``; any closed-loop output).
    model : DriverModel, optional
        The already built closed loop.

    Returns
    -------
    FrequencyResponse
        Keys ``"theta_sw/e"`` [rad/m], ``"theta_sw/psi"`` [-],
        ``"u/e"`` [N m/m], ``"u/psi"`` [N m/rad].  ``n_unstable_poles`` counts
        the poles of the cut system outside the unit circle (the driver's
        controller alone need not be stable); the closed loop need not be
        stable for this transfer to exist.

    Raises
    ------
    UnstableClosedLoop
        If a Riccati equation has no stabilising solution.
    """
    model = _model(params, trial, model)
    sys = open_visual_loop(params, trial, channels=VISUAL_CHANNELS, model=model)
    outputs = _names(outputs, CLOSED_LOOP_OUTPUTS, "output")
    w = _check_omega(omega, trial.dt)
    rows = [CLOSED_LOOP_OUTPUTS.index(o) for o in outputs]
    A = np.asarray(sys.A)
    B, C, D = np.asarray(sys.B)[:, :2], np.asarray(sys.C)[rows], np.asarray(sys.D)[rows, :2]
    system = "driver alone (visual loops cut at e, psi)"
    return _response(
        A, B, C, D, w, trial, outputs=outputs, inputs=VISUAL_CHANNELS, system=system, n_unstable_poles=_n_unstable(A)
    )


_CUT = (
    "loop broken at the driver's lateral-error input (the signal e = y - r entering the visual delay "
    "line); L = -e/e_in with the heading, muscle-spindle, reflex and tyre-force loops closed"
)


def loop_transfer(params, trial, *, model: DriverModel | None = None) -> control.StateSpace:
    """The path-following loop transfer ``L(z)`` as a discrete ``control.StateSpace``.

    Cut at the lateral-error input (:func:`open_visual_loop` with
    ``channels=("e",)``): ``L = -e/e_in``, sign chosen so that the loop is
    a negative-feedback loop, ``e/r = -1/(1 + L)``, ``y/r = L/(1 + L)``.
    Input ``e_in`` [m], output ``y_L`` [m].
    """
    sys = open_visual_loop(params, trial, channels=("e",), model=model)
    row = CLOSED_LOOP_OUTPUTS.index("e")
    return control.ss(
        sys.A,
        np.asarray(sys.B)[:, :1],
        -np.asarray(sys.C)[row : row + 1],
        np.zeros((1, 1)),
        trial.dt,
        inputs=["e_in"],
        outputs=["y_L"],
        states=list(sys.state_labels),
        name="path_loop",
    )


def path_loop_margins(params, trial, *, omega=None, model: DriverModel | None = None) -> LoopMargins:
    """Crossover frequency and phase margin of the path-following loop.

    The loop is broken at the driver's lateral-error input (see
    :func:`loop_transfer`; the handwheel angle and the steer angle are not
    discrete signals of the model, so the loop cannot be broken there
    exactly).  ``L`` is evaluated exactly on the grid ``omega``
    (:func:`evaluate_ss`); ``control.stability_margins`` (``returnall``) on
    that ``control.frd`` finds every gain and phase crossover; each gain
    crossover is then refined by Brent's method on the exact ``|L| - 1``
    between its grid neighbours.

    Parameters
    ----------
    params : DriverParams
    trial : Trial
    omega : array_like, optional
        Search band, ascending [rad/s] (default 1500 log-spaced points from
        1e-3 rad/s to 0.999 ``pi/dt``).  Crossovers outside it are not found.
    model : DriverModel, optional
        The already built closed loop.

    Returns
    -------
    LoopMargins
        ``crossover_frequency`` and ``phase_margin`` are None, with a one-line
        ``reason``, when there is no crossover in the band or no loop (a
        Riccati equation without a stabilising solution); never raises for
        those.
    """
    model = _model(params, trial, model)
    w = frequency_grid(trial, n=1500, omega_min=1e-3) if omega is None else _check_omega(omega, trial.dt)
    if w.size < 2 or np.any(np.diff(w) <= 0):
        raise ParameterError("omega must be ascending with at least 2 points")
    band = (float(w[0]), float(w[-1]))
    if model.status == "riccati_failed":
        return LoopMargins(None, None, f"no loop: {model.reason}", omega_range=band, cut=_CUT)
    Ls = loop_transfer(params, trial, model=model)
    A, B, C, D = (np.asarray(M) for M in (Ls.A, Ls.B, Ls.C, Ls.D))
    ev = _Evaluator(A, B, C, D, trial.dt)
    L = ev(w)[0, 0]
    eig = scipy.linalg.eigvals(A, check_finite=False)
    n_unst = int(np.sum(np.abs(eig) > 1.0 + _UNIT_LIKE))
    n_int = int(np.sum(np.abs(eig - 1.0) <= _UNIT_LIKE))

    gm, pm, sm, wpc, wgc, wms = control.stability_margins(control.frd(L, w), returnall=True)

    def excess(x):
        return abs(ev([x])[0, 0, 0]) - 1.0

    crossings = []
    for wc in np.atleast_1d(wgc):
        k = int(np.clip(np.searchsorted(w, wc), 1, w.size - 1))
        lo, hi = w[k - 1], w[k]
        if excess(lo) * excess(hi) < 0:
            wc = scipy.optimize.brentq(excess, lo, hi, xtol=1e-14 * hi, rtol=1e-13)
        crossings.append(float(wc))
    crossings = sorted(set(crossings))
    pms = []
    for wc in crossings:
        Lc = ev([wc])[0, 0, 0]
        pms.append(float(np.remainder(np.angle(Lc), 2 * math.pi) - math.pi))
    gm = np.atleast_1d(gm)
    wpc = np.atleast_1d(wpc)
    if gm.size:
        with np.errstate(divide="ignore"):
            i = int(np.argmin(np.abs(np.log(gm))))
        gain_margin, w_pc = float(gm[i]), float(wpc[i])
    else:
        gain_margin, w_pc = float("inf"), None
    isl = int(np.argmin(np.abs(1.0 + L)))
    common = dict(
        crossovers=tuple(crossings),
        phase_margins=tuple(pms),
        gain_margin=gain_margin,
        phase_crossover_frequency=w_pc,
        stability_margin=float(np.abs(1.0 + L[isl])),
        stability_margin_frequency=float(w[isl]),
        omega_range=band,
        closed_loop_stable=model.is_stable,
        n_unstable_open_loop_poles=n_unst,
        n_integrators=n_int,
        cut=_CUT,
    )
    if not crossings:
        mag = np.abs(L)
        side = "above" if mag.min() > 1.0 else "below"
        reason = (
            f"no crossover: |L| stays {side} 1 in [{band[0]:.4g}, {band[1]:.4g}] rad/s "
            f"(|L| from {mag.min():.3g} to {mag.max():.3g})"
        )
        return LoopMargins(None, None, reason, **common)
    return LoopMargins(crossings[-1], pms[-1], "", **common)
