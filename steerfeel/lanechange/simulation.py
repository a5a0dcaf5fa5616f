"""Open- and closed-loop simulation of a lane-change driver model on a record segment.

A segment [start, stop) of a record never starts from zero:

* the plant state at ``start`` (lateral position y, velocity h and the d_S
  inputs in the plant's delay line) is reconstructed from the measured plant
  input u_p = theta_sw + wind through the known plant from the start of the
  record (:meth:`LaneChangePlant.reconstruct`);
* the driver model's state (its delay line and filter) is that of its
  difference equation A(q) theta_sw = sum_j B_j(q) u_j fed with the measured
  error, the reconstructed heading psi and the measured theta_sw before
  ``start``.

Open loop (:func:`open_loop`): the model is driven by the measured error (and
reconstructed psi).  Closed loop (:func:`closed_loop`): the model drives the
known plant, whose inputs are the measured desired lane and wind.

The closed loop is stepped through blocks of d_S samples: inside a block the
plant output and its end state depend only on plant inputs of earlier blocks
(the plant's transport delay), so each block is a handful of vectorised
operations (cumulative sums for the plant, a convolution and one
``scipy.signal.lfilter`` call for the driver) and the result equals the
sample-by-sample recursion to rounding.  (Continuing instead with the
closed-loop difference equation D_cl theta_sw = N_lane lane + N_wind wind of
degree about d_S + d_r was measured 2-3x faster but loses up to 1e-6
relative on McRuer models, whose slowest closed-loop pole lies within 1e-4 of
the unit circle; it is not used.)
Stability is decided from the roots of D_cl (common factors 1 - z^-1 of D_cl
and both numerators removed first: the McRuer model's washout cancels one
plant integrator, which leaves the lateral position with a genuine pole at
z = 1 that theta_sw does not see).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.signal

from steerfeel.contract import register_driver_model
from steerfeel.errors import DataError, ParameterError
from steerfeel.lanechange.models import MODELS, DriverPolynomials, get_model
from steerfeel.lanechange.plant import LaneChangePlant

__all__ = [
    "closed_loop",
    "open_loop",
    "closed_loop_polynomials",
    "loop_stability",
    "LoopStability",
    "STABILITY_TOL",
    "LaneChangeDriver",
]

STABILITY_TOL = 1e-9
"""float: a closed loop is unstable when its spectral radius exceeds 1 + STABILITY_TOL [-]."""

_DIVERGED = 1e12
"""float: |theta_sw| [rad] beyond which a simulation is stopped as diverged."""


def _poly_mul(a, b):
    return np.convolve(np.asarray(a, float), np.asarray(b, float))


def _poly_add(*polys):
    n = max(len(p) for p in polys)
    out = np.zeros(n)
    for p in polys:
        out[: len(p)] += p
    return out


def _deflate_unit_root(den, nums, *, tol=1e-10):
    """Remove common factors (1 - q) of ``den`` and every numerator (q = z^-1)."""
    den = np.asarray(den, float)
    nums = [np.asarray(n, float) for n in nums]
    while len(den) > 1:
        scale = np.sum(np.abs(den))
        if abs(den.sum()) > tol * scale or any(abs(n.sum()) > tol * max(np.sum(np.abs(n)), 1e-300) for n in nums):
            break
        den = np.cumsum(den)[:-1]
        nums = [np.cumsum(n)[:-1] if len(n) > 1 else n * 0.0 for n in nums]
    return den, nums


def closed_loop_polynomials(poly: DriverPolynomials, plant: LaneChangePlant):
    """Closed-loop difference equation of driver and plant.

    Returns
    -------
    (D_cl, N_lane, N_wind) : numpy.ndarray
        Polynomials in q = z^-1 with D_cl theta_sw = N_lane lane + N_wind wind.
    """
    one_q = np.array([1.0, -1.0])
    one_q2 = np.array([1.0, -2.0, 1.0])
    py_num, _ = plant.position_polynomials()
    pp_num, _ = plant.heading_polynomials()
    B_e = poly.numerator("error")
    B_psi = poly.numerator("psi")
    D = _poly_add(_poly_mul(one_q2, poly.A), _poly_mul(B_e, py_num), -_poly_mul(_poly_mul(B_psi, one_q), pp_num))
    N_lane = _poly_mul(one_q2, B_e)
    N_wind = _poly_add(-_poly_mul(B_e, py_num), _poly_mul(_poly_mul(B_psi, one_q), pp_num))
    return D, N_lane, N_wind


@dataclass(frozen=True)
class LoopStability:
    """Stability of a driver model in closed loop with the plant.

    Attributes
    ----------
    stable : bool
        Spectral radius <= 1 + STABILITY_TOL.
    spectral_radius : float
        Largest ``|pole|`` of the closed loop (theta_sw's poles) [-].
    position_unit_pole : bool
        The lateral position keeps a pole at z = 1 (McRuer's washout): it is
        marginally stable, an offset is never corrected.
    """

    stable: bool
    spectral_radius: float
    position_unit_pole: bool


def loop_stability(poly: DriverPolynomials, plant: LaneChangePlant) -> LoopStability:
    """Closed-loop stability from the roots of D_cl (common 1 - z^-1 factors removed)."""
    D, N_lane, N_wind = closed_loop_polynomials(poly, plant)
    Dd, _ = _deflate_unit_root(D, [N_lane, N_wind])
    Dd = np.trim_zeros(Dd, "b")
    roots = np.roots(Dd) if len(Dd) > 1 else np.zeros(0)
    rho = float(np.max(np.abs(roots))) if roots.size else 0.0
    if not np.isfinite(rho):
        rho = np.inf
    return LoopStability(
        stable=bool(rho <= 1.0 + STABILITY_TOL),
        spectral_radius=rho,
        position_unit_pole=bool(len(Dd) < len(np.trim_zeros(D, "b"))),
    )


def _segment(start, stop, n):
    if not (isinstance(start, (int, np.integer)) and isinstance(stop, (int, np.integer))):
        raise ParameterError(f"segment bounds must be integer sample indices (got {start!r}, {stop!r})")
    if not (0 <= start < stop <= n):
        raise ParameterError(f"segment [{start}, {stop}) is not inside the record (0..{n})")
    return int(start), int(stop)


def _driver_inputs(poly, error, psi):
    sig = {"error": error, "psi": psi}
    for name in poly.B:
        if name not in sig or sig[name] is None:
            raise DataError(f"driver model needs input {name!r}")
    return sig


def _ar_state(A, theta_past):
    """lfilter state of 1/A from past outputs (most recent last)."""
    na = len(A) - 1
    if na == 0:
        return np.zeros(0)
    past = np.zeros(na)
    m = min(na, len(theta_past))
    if m:
        past[-m:] = theta_past[-m:]
    return scipy.signal.lfiltic([1.0], A, past[::-1])


def _split_delay(B):
    """(leading zeros, the rest): B(q) = q^k0 B'(q), so the delay is an index shift, not a convolution."""
    nz = np.flatnonzero(B)
    k0 = int(nz[0]) if nz.size else len(B) - 1
    return k0, np.asarray(B[k0:], float)


def _fir(B, u, start, stop):
    """sum_i B[i] u(k - i) for k in [start, stop); u before 0 is zero."""
    k0, Bt = _split_delay(B)
    nb = len(Bt)
    lo = start - k0 - (nb - 1)
    hi = stop - k0
    if lo >= 0:
        window = u[lo:hi]
    else:
        window = np.concatenate([np.zeros(-lo), u[: max(hi, 0)]])[: hi - lo]
    return np.convolve(window, Bt, mode="valid")


def open_loop(poly: DriverPolynomials, *, error, theta_sw, psi=None, start, stop):
    """The driver model driven by the measured inputs over [start, stop).

    Parameters
    ----------
    poly : DriverPolynomials
        The model (``LaneChangeModel.polynomials(params, delay)``).
    error : array_like
        Measured control error lane - y [m] over the whole record.
    theta_sw : array_like
        Measured steering-wheel angle [rad] (only samples before ``start`` are
        used: the model's initial filter state).
    psi : array_like, optional
        Heading [rad] (reconstructed, see :meth:`LaneChangePlant.reconstruct`);
        needed by models that feed it back.
    start, stop : int
        Segment [samples].

    Returns
    -------
    numpy.ndarray
        Simulated theta_sw [rad] over the segment.
    """
    error = np.asarray(error, float)
    theta = np.asarray(theta_sw, float)
    start, stop = _segment(start, stop, error.size)
    sig = _driver_inputs(poly, error, None if psi is None else np.asarray(psi, float))
    s = np.zeros(stop - start)
    for name, B in poly.B.items():
        s += _fir(B, sig[name], start, stop)
    zi = _ar_state(poly.A, theta[:start])
    if zi.size == 0:
        return s / poly.A[0]
    return scipy.signal.lfilter([1.0], poly.A, s, zi=zi)[0]


def closed_loop(
    poly: DriverPolynomials,
    *,
    plant: LaneChangePlant,
    lane,
    wind,
    error,
    theta_sw,
    start,
    stop,
    reconstruction=None,
    remnant=None,
    check_stability=True,
):
    """The driver model in closed loop with the known plant over [start, stop).

    Parameters
    ----------
    poly : DriverPolynomials
        The model.
    plant : LaneChangePlant
        The known vehicle.
    lane, wind : array_like
        Measured desired lane [m] and wind [rad] over the whole record (the
        loop's inputs).
    error, theta_sw : array_like
        Measured control error [m] and steering-wheel angle [rad]; only samples
        before ``start`` are used (initial state).
    start, stop : int
        Segment [samples].
    reconstruction : dict, optional
        ``plant.reconstruct(theta_sw + wind, lane - error, stop=start)``, if
        already computed (it depends only on the data and ``start``).
    check_stability : bool
        Compute ``stable`` and ``spectral_radius`` from the closed-loop
        polynomial (a few ms; an optimiser that only needs the simulation
        passes False and gets None for both).
    remnant : array_like, optional
        Added to the model's output over the segment [rad] (a virtual
        driver's remnant): theta_sw = model response + remnant.  The model's
        own filter state carries the response only.

    Returns
    -------
    dict
        ``theta_sw`` [rad], ``error`` [m], ``y`` [m], ``h`` [m/s], ``psi``
        [rad] over the segment; ``stable`` (bool), ``spectral_radius`` [-],
        ``diverged`` (True if the simulation was stopped because theta_sw
        exceeded 1e12 rad; the outputs are then NaN from that sample on).
    """
    lane = np.asarray(lane, float)
    wind = np.asarray(wind, float)
    error_m = np.asarray(error, float)
    theta_m = np.asarray(theta_sw, float)
    n_all = lane.size
    for name, x in (("wind", wind), ("error", error_m), ("theta_sw", theta_m)):
        if x.size != n_all:
            raise DataError(f"closed_loop: {name} has {x.size} samples but lane has {n_all}")
    start, stop = _segment(start, stop, n_all)
    if plant.d_S < 1:
        raise ParameterError("closed_loop: the blocked simulation needs a plant delay d_S >= 1 sample")
    stab = loop_stability(poly, plant) if check_stability else None
    if reconstruction is None:
        reconstruction = plant.reconstruct(theta_m + wind, lane - error_m, stop=start)
    y0, h0, _ = reconstruction["state"]  # the delay line is the measured u_p, rebuilt below

    n = stop - start
    nb = max(len(B) for B in poly.B.values())
    P = max(nb, len(poly.A), plant.d_S + 3, 3)

    # extended signals: P samples of the past (measured / reconstructed), then the segment
    def past(x, fill=0.0):
        out = np.full(P, fill, float)
        m = min(P, start)
        if m:
            out[P - m :] = x[start - m : start]
        return out

    ext_theta = np.concatenate([past(theta_m), np.zeros(n)])
    ext_err = np.concatenate([past(error_m), np.zeros(n)])
    psi_rec = reconstruction["psi"]
    ext_psi = np.concatenate([past(psi_rec), np.zeros(n)])
    ext_wind = np.concatenate([past(wind), wind[start:stop]])
    ext_lane = np.concatenate([past(lane), lane[start:stop]])
    ext_up = ext_theta + ext_wind  # past part = measured u_p

    inputs = {"error": ext_err, "psi": ext_psi}
    split = {name: _split_delay(B) for name, B in poly.B.items()}
    if remnant is None:
        rem = np.zeros(n)
    else:
        rem = np.asarray(remnant, float)
        if rem.shape != (n,):
            raise DataError(f"closed_loop: remnant must have {n} samples (the segment), got {rem.shape}")
    # Block length: theta_sw(k) needs error and psi up to k - k0 (k0 = min over the inputs of the
    # leading zeros of B: the driver's delay), and the plant's y, h up to time t and its state at
    # t + 1 need plant inputs up to t - d_S.  So a block of L = d_S + k0 samples needs only plant
    # inputs of earlier blocks; the plant is advanced just as far as each block needs.
    lead = min(k0 for k0, _ in split.values())
    L = max(1, plant.d_S + lead)
    K, T, U = plant.K_S, plant.Ts, plant.U
    zi = _ar_state(poly.A, theta_m[:start])
    y_seg = np.empty(n)
    h_seg = np.empty(n)
    ycur, hcur = y0, h0
    tp = 0  # next plant time (segment index) whose y, h are not yet known
    diverged = False

    def advance_plant(t_end):
        """y, h (and error, psi) for segment times [tp, t_end)."""
        nonlocal ycur, hcur, tp
        m = t_end - tp
        if m <= 0:
            return
        i0 = P + tp
        u_d = ext_up[i0 - plant.d_S : i0 - plant.d_S + m]
        hh = hcur + np.concatenate([[0.0], np.cumsum(K * T * u_d)])
        yy = ycur + np.concatenate([[0.0], np.cumsum(T * hh[:-1])])
        y_seg[tp:t_end], h_seg[tp:t_end] = yy[:-1], hh[:-1]
        ycur, hcur = yy[-1], hh[-1]
        ext_err[i0 : i0 + m] = ext_lane[i0 : i0 + m] - yy[:-1]
        ext_psi[i0 : i0 + m] = hh[:-1] / U
        tp = t_end

    def run_blocks(b_start, b_stop):
        nonlocal zi, diverged
        b0 = b_start
        while b0 < b_stop:
            b1 = min(b0 + L, b_stop)
            m = b1 - b0
            i0 = P + b0
            # plant outputs the block's driver inputs need (earliest: error at b1 - 1 - k0_e)
            advance_plant(min(n, max(tp, b1 - lead)))
            s = np.zeros(m)
            for name, (k0, Bt) in split.items():
                j1 = i0 + m - k0
                s += np.convolve(inputs[name][j1 - m - (len(Bt) - 1) : j1], Bt, mode="valid")
            if zi.size:
                th, zi = scipy.signal.lfilter([1.0], poly.A, s, zi=zi)
            else:
                th = s / poly.A[0]
            th = th + rem[b0:b1]
            ext_theta[i0 : i0 + m] = th
            ext_up[i0 : i0 + m] = th + ext_wind[i0 : i0 + m]
            if not np.all(np.abs(th) < _DIVERGED):
                diverged = True
                return b1
            b0 = b1
        advance_plant(n)
        return b_stop

    with np.errstate(over="ignore", invalid="ignore"):
        reached = run_blocks(0, n)
        if diverged:
            advance_plant(n)
    theta_seg = ext_theta[P:].copy()
    if diverged:
        # from the first sample at or beyond the divergence limit on, nothing is meaningful
        first = int(np.argmax(~(np.abs(theta_seg[:reached]) < _DIVERGED)))
        theta_seg[first:] = y_seg[first:] = h_seg[first:] = np.nan
    return {
        "theta_sw": theta_seg,
        "error": lane[start:stop] - y_seg,
        "y": y_seg,
        "h": h_seg,
        "psi": h_seg / U,
        "stable": None if stab is None else stab.stable,
        "spectral_radius": None if stab is None else stab.spectral_radius,
        "diverged": diverged,
    }


class LaneChangeDriver:
    """A lane-change driver filter (McRuer or Donges) under the driver-model contract.

    The adapter of :class:`steerfeel.lanechange.models.LaneChangeModel` to
    :class:`steerfeel.contract.DriverModelProtocol`: the driver alone, its
    output ``theta_sw`` from rest (:func:`open_loop` with no past) for the
    signals it feeds back.  Registered as ``"mcruer"``, ``"mcruer1"`` and
    ``"donges"``.

    Parameters
    ----------
    model : str
        ``"mcruer"``, ``"mcruer1"`` or ``"donges"``.
    params : dict of str to float
        The model's discrete coefficients (:attr:`LaneChangeModel.param_names`)
        plus ``"delay"``, the driver delay [samples].
    trial : object, optional
        The conditions (e.g. the sample period [s]); kept, unused: the
        discrete coefficients already carry the sample period.

    Attributes
    ----------
    input_names : tuple of str
        ``("error",)``, plus ``"psi"`` for Donges: control error [m], heading [rad].
    output_names : tuple of str
        ``("theta_sw",)``: steering-wheel angle [rad].
    is_stable : bool
        Whether the driver's own filter poles lie inside the unit circle.
    polynomials : DriverPolynomials
        The model's difference equation.
    """

    output_names = ("theta_sw",)

    def __init__(self, model, params, trial=None):
        self.structure = get_model(model)
        coefficients = dict(params)
        if "delay" not in coefficients:
            raise ParameterError(f"{self.structure.name}: params need 'delay' [samples] besides the coefficients")
        delay = coefficients.pop("delay")
        self.params = self.structure.check_params(coefficients)
        self.delay = delay
        self.trial = trial
        self.polynomials = self.structure.polynomials(self.params, delay)
        self.input_names = tuple(self.structure.inputs)
        self.is_stable = bool(np.all(np.abs(self.structure.poles(self.params)) < 1.0))

    def predict(self, *, outputs=("theta_sw",), **inputs) -> dict:
        """The steering-wheel angle from rest for the fed-back signals.

        Parameters
        ----------
        outputs : sequence of str, optional
            Only ``("theta_sw",)`` (or ``None``, the same).
        **inputs : ndarray
            ``error`` [m] (and ``psi`` [rad] for Donges), one value per sample.

        Returns
        -------
        dict of str to ndarray
            ``{"theta_sw": ...}`` [rad].
        """
        unknown = sorted(set(inputs) - set(self.input_names))
        if unknown:
            raise ParameterError(
                f"{self.structure.name}: unknown input '{unknown[0]}' (known: {', '.join(self.input_names)})"
            )
        if outputs is not None and tuple(outputs) != self.output_names:
            raise ParameterError(f"{self.structure.name}: the only output is theta_sw, got {outputs!r}")
        error = np.asarray(inputs.get("error"), float)
        n = error.size
        theta = open_loop(
            self.polynomials,
            error=error,
            theta_sw=np.zeros(n),
            psi=None if inputs.get("psi") is None else np.asarray(inputs["psi"], float),
            start=0,
            stop=n,
        )
        return {"theta_sw": theta}


for _name in MODELS:
    register_driver_model(_name, functools.partial(LaneChangeDriver, _name))
