"""Scaling the process noise W to the measured prediction error (item 4 of the identification issue).

After step 1 of the procedure of Niu & Cole [1]_ (section 4.2, after Nash &
Cole), ``W`` is set so that the model's own handwheel-angle noise variance
equals the variance of the prediction error:

    g(W) = sum_i sigma^2_model,i(W) - sum_i var(theta_sw_sim,i(W) - theta_sw_exp,i) = 0,

over the trials ``i`` being fitted, where ``sigma^2_model,i`` is the
stationary ``theta_sw`` variance due to all four noises
(:meth:`steerfeel.DriverModel.noise_covariance`) and ``theta_sw_sim,i`` is
re-simulated at each ``W`` (W changes the Kalman gain too).  The root is
bracketed inside W's bounds; where none exists the fit says so and keeps W
at the bound.

The standard error of W comes from this equation by the delta method.  W is
an implicit function W(R, theta) of the summed residual variance ``R`` and of
the other parameters ``theta``, so both contribute:

    var(W) = var(R) / g_W^2  +  (g_theta / g_W)' cov(theta) (g_theta / g_W),

with ``g_W = dg/dW`` and ``g_theta = dg/dtheta`` (central differences,
W held fixed), ``var(R)`` from Bartlett's formula for the variance of a
sample variance of a correlated Gaussian sequence,
``var(s^2) = (2/N) sum_{|tau|<M} gamma(tau)^2``, and ``cov(theta)`` the
covariance of the other estimates (:mod:`identification.fit.uncertainty`).  The
second term is what :func:`scale_process_noise` alone leaves out: the
model's noise variance depends strongly on the measurement-noise stds and
on the time constants, so their errors pass into W
(:func:`propagate_W_uncertainty`; docs/validation.md shows the coverage).

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024.
.. [2] M. S. Bartlett, "On the theoretical specification and sampling
   properties of autocorrelated time-series", J. R. Stat. Soc. Suppl. 8(1),
   27-41, 1946.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

import steerfeel as sf

__all__ = ["NoiseScaling", "noise_balance", "scale_process_noise", "sample_variance_se", "propagate_W_uncertainty"]


@dataclass(frozen=True)
class NoiseScaling:
    """Outcome of the W scaling.

    Attributes
    ----------
    W : float
        Scaled process-noise std [N m] (at a bound if no root exists).
    se : float
        Its standard error [N m] (delta method; nan at a bound).
    bracketed : bool
        Whether a root was found inside the bounds.
    message : str
        One line describing the outcome.
    model_variance, residual_variance : float
        Both sides of the equation at the returned W [rad^2], summed over trials.
    """

    W: float
    se: float
    bracketed: bool
    message: str
    model_variance: float
    residual_variance: float


def sample_variance_se(x, *, max_lag=None) -> float:
    """Standard error of the sample variance of a correlated sequence (Bartlett).

    Parameters
    ----------
    x : ndarray
        The sequence.
    max_lag : int, optional
        Largest lag summed (default ``min(N // 10, 2000)``).
    """
    x = np.asarray(x, float) - np.mean(x)
    n = len(x)
    m = min(n // 10, 2000) if max_lag is None else int(max_lag)
    f = np.fft.rfft(x, 2 * n)
    acov = np.fft.irfft(f * np.conj(f))[: m + 1] / n
    s = acov[0] ** 2 + 2.0 * np.sum(acov[1:] ** 2)
    return float(math.sqrt(2.0 * s / n))


def noise_balance(targets, params):
    """Both sides of the W equation at ``params``: (model variance, residual variance, residuals).

    Returns ``None`` if a closed loop is unstable.
    """
    model_var = 0.0
    resid_var = 0.0
    residuals = []
    for tg in targets:
        model = sf.DriverModel(params, tg.trial)
        if not model.is_stable:
            return None
        sim = model.predict(tg.r, tg.T_d)["theta_sw"]
        k0, k1 = tg.window
        res = sim[k0:k1] - tg.theta_sw[k0:k1]
        model_var += model.noise_covariance(outputs=("theta_sw",)).var("theta_sw")
        resid_var += float(np.var(res))
        residuals.append(res)
    return model_var, resid_var, residuals


def scale_process_noise(targets, params, *, bounds=None, rtol=1e-6) -> NoiseScaling:
    """Solve the noise-variance equation for W (other parameters fixed).

    Parameters
    ----------
    targets : sequence of TrialTarget
        Trials being fitted.
    params : DriverParams
        Current parameters (W is replaced).
    bounds : tuple of float, optional
        ``(lower, upper)`` of W [N m] (default: ``steerfeel.default_bounds()['W']``).
    rtol : float
        Relative tolerance on W.

    Returns
    -------
    NoiseScaling
    """
    lo, hi = sf.default_bounds()["W"] if bounds is None else bounds

    def g(W):
        out = noise_balance(targets, params.replace(W=W))
        if out is None:
            return float("nan")
        return out[0] - out[1]

    g_lo, g_hi = g(lo), g(hi)
    if not (math.isfinite(g_lo) and math.isfinite(g_hi)):
        W = float(params.W)
        return NoiseScaling(
            W,
            float("nan"),
            False,
            "W not scaled: the closed loop is unstable at a bound of W",
            float("nan"),
            float("nan"),
        )

    def kept_at(bound, message):
        # no root in [lo, hi]: W stays at the bound, with the variances there
        mv, rv, _ = noise_balance(targets, params.replace(W=bound))
        return NoiseScaling(float(bound), float("nan"), False, message, mv, rv)

    if g_lo > 0:
        return kept_at(
            lo,
            f"no root: the model's noise already exceeds the prediction-error variance at the "
            f"lower bound W = {lo:g} N m (measurement noise alone explains the residual); "
            f"W kept at the bound",
        )
    if g_hi < 0:
        return kept_at(
            hi,
            f"no root: the prediction-error variance exceeds the model's noise even at the upper "
            f"bound W = {hi:g} N m; W kept at the bound",
        )
    # solve in log W (the equation is smooth and monotone-ish there)
    z = scipy.optimize.brentq(lambda lz: g(math.exp(lz)), math.log(lo), math.log(hi), rtol=rtol, xtol=1e-12)
    W = math.exp(z)
    mv, rv, residuals = noise_balance(targets, params.replace(W=W))
    h = 1e-3 * W
    dg = (g(W + h) - g(W - h)) / (2 * h)
    se_r = math.sqrt(sum(sample_variance_se(r) ** 2 for r in residuals))
    se = se_r / abs(dg) if dg != 0 else float("inf")
    return NoiseScaling(W, se, True, f"W scaled to {W:.4g} N m (model and prediction-error variances balanced)", mv, rv)


def _g(targets, params):
    out = noise_balance(targets, params)
    return float("nan") if out is None else out[0] - out[1]


def propagate_W_uncertainty(targets, params, *, names, cov, bounds=None, step=1e-3) -> dict:
    """Standard error of the scaled W with the other parameters' uncertainty propagated.

    Parameters
    ----------
    targets : sequence of TrialTarget
        The trials of the W equation.
    params : DriverParams
        The parameter set (W as scaled, the others as estimated).
    names : sequence of str
        The other estimated parameters (order of ``cov``).
    cov : array_like
        Their covariance (physical units), shape ``(p, p)``; NaN entries make
        the propagated term NaN.
    bounds : dict, optional
        Bounds per parameter (default ``steerfeel.default_bounds()``): a
        parameter whose range includes 0 gets an absolute step of ``step``
        times its bound width, the others a relative step ``step``.
    step : float
        Relative finite-difference step.

    Returns
    -------
    dict
        ``se`` (total) [N m], ``se_sampling`` (the residual-variance term
        alone, as :func:`scale_process_noise`), ``se_parameters`` (the
        propagated term), ``dW_dtheta`` per parameter [N m per unit], and
        ``W_resolved``: the root of the equation at ``params`` itself (W
        scaled after step 1 and then fixed need not balance the final set;
        the difference is reported, not applied).
    """
    bounds = sf.default_bounds() if bounds is None else bounds
    W = float(params.W)
    h = step * W
    g_W = (_g(targets, params.replace(W=W + h)) - _g(targets, params.replace(W=W - h))) / (2 * h)
    out = noise_balance(targets, params)
    nan = float("nan")
    if out is None or not math.isfinite(g_W) or g_W == 0.0:
        return {"se": nan, "se_sampling": nan, "se_parameters": nan, "dW_dtheta": {}, "W_resolved": nan}
    se_sampling = math.sqrt(sum(sample_variance_se(r) ** 2 for r in out[2])) / abs(g_W)
    grad = []
    for name in names:
        x = float(getattr(params, name))
        lo, hi = bounds[name]
        d = step * (hi - lo) if lo <= 0.0 else step * abs(x)
        up, dn = min(x + d, hi), max(x - d, lo)
        grad.append((_g(targets, params.replace(**{name: up})) - _g(targets, params.replace(**{name: dn}))) / (up - dn))
    dW = -np.asarray(grad) / g_W
    cov = np.asarray(cov, float)
    var_par = float(dW @ cov @ dW) if cov.shape == (len(names), len(names)) else nan
    se_par = math.sqrt(var_par) if math.isfinite(var_par) and var_par >= 0.0 else nan
    resolved = scale_process_noise(targets, params, bounds=bounds["W"])
    return {
        "se": math.hypot(se_sampling, se_par),
        "se_sampling": se_sampling,
        "se_parameters": se_par,
        "dW_dtheta": dict(zip(names, dW.tolist())),
        "W_resolved": resolved.W if resolved.bracketed else nan,
    }
