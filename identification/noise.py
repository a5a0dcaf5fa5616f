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

The standard error of W comes from this equation by the delta method:
``se(W) = se(R) / |g'(W)|`` with ``R`` the summed residual variance and
``se(R)`` from Bartlett's formula for the variance of a sample variance of a
correlated Gaussian sequence, ``var(s^2) = (2/N) sum_{|tau|<M} gamma(tau)^2``.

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

__all__ = ["NoiseScaling", "noise_balance", "scale_process_noise", "sample_variance_se"]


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
    acov = np.fft.irfft(f * np.conj(f))[:m + 1] / n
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
        return NoiseScaling(W, float("nan"), False, "W not scaled: the closed loop is unstable at a bound of W",
                            float("nan"), float("nan"))
    if g_lo > 0:
        mv, rv, _ = noise_balance(targets, params.replace(W=lo))
        return NoiseScaling(float(lo), float("nan"), False,
                            f"no root: the model's noise already exceeds the prediction-error variance at the "
                            f"lower bound W = {lo:g} N m (measurement noise alone explains the residual); "
                            f"W kept at the bound", mv, rv)
    if g_hi < 0:
        mv, rv, _ = noise_balance(targets, params.replace(W=hi))
        return NoiseScaling(float(hi), float("nan"), False,
                            f"no root: the prediction-error variance exceeds the model's noise even at the upper "
                            f"bound W = {hi:g} N m; W kept at the bound", mv, rv)
    # solve in log W (the equation is smooth and monotone-ish there)
    z = scipy.optimize.brentq(lambda lz: g(math.exp(lz)), math.log(lo), math.log(hi), rtol=rtol, xtol=1e-12)
    W = math.exp(z)
    mv, rv, residuals = noise_balance(targets, params.replace(W=W))
    h = 1e-3 * W
    dg = (g(W + h) - g(W - h)) / (2 * h)
    se_r = math.sqrt(sum(sample_variance_se(r) ** 2 for r in residuals))
    se = se_r / abs(dg) if dg != 0 else float("inf")
    return NoiseScaling(W, se, True, f"W scaled to {W:.4g} N m (model and prediction-error variances balanced)",
                        mv, rv)
