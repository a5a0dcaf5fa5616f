"""Goodness-of-fit metrics shared by every fit in the toolkit.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, eq. (4).
.. [2] J. E. Nash and J. V. Sutcliffe, "River flow forecasting through
   conceptual models part I", J. Hydrology 10(3), 282-290, 1970
   (model efficiency).
"""

from __future__ import annotations

import numpy as np

from steerfeel.errors import DataError

__all__ = ["vaf", "model_efficiency"]


def _pair(measured, simulated):
    y = np.asarray(measured, float)
    s = np.asarray(simulated, float)
    if y.shape != s.shape:
        raise DataError(f"measured and simulated differ in shape: {y.shape} vs {s.shape}")
    return y, s


def vaf(measured, simulated) -> float:
    """Variance accounted for [%], exactly eq. (4) of [1]_ (not mean-removed).

    ``VAF = (1 - sum (sim - exp)^2 / sum exp^2) * 100``.  The one definition
    of the toolkit: the fits, the Box-Jenkins estimator and the figures all
    call it.

    Parameters
    ----------
    measured : array_like
        Measured signal ``exp`` [unit of the signal].
    simulated : array_like
        Simulated signal ``sim``, same shape [unit of the signal].

    Returns
    -------
    float
        VAF [%]; 100 for a perfect fit, unbounded below.  NaN if any sample
        of either signal is not finite (a diverged simulation has no VAF;
        nothing is masked).

    Raises
    ------
    DataError
        If the shapes differ, or the measured signal has no energy
        (``sum exp^2 == 0``: identically zero, or empty): the VAF is then
        undefined.
    """
    y, s = _pair(measured, simulated)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(s))):
        return float("nan")
    den = float(np.sum(y**2))
    if den == 0.0:
        raise DataError("VAF undefined: the measured signal is identically zero")
    return float((1.0 - np.sum((s - y) ** 2) / den) * 100.0)


def model_efficiency(measured, simulated) -> float:
    """Model efficiency ME [-] (Nash-Sutcliffe, mean-removed) [2]_.

    ``ME = 1 - sum (exp - sim)^2 / sum (exp - mean(exp))^2``.  The one
    definition of the toolkit (the fits and the lane-change study call it).

    Parameters
    ----------
    measured : array_like
        Measured signal ``exp`` [unit of the signal].
    simulated : array_like
        Simulated signal ``sim``, same shape [unit of the signal].

    Returns
    -------
    float
        ME [-]; 1 for a perfect fit, 0 for the measured mean, unbounded
        below.  NaN if any sample of either signal is not finite (nothing is
        masked).

    Raises
    ------
    DataError
        If the shapes differ, or the measured signal has no variance
        (constant, a single sample, or empty): the ME is then undefined.
    """
    y, s = _pair(measured, simulated)
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(s))):
        return float("nan")
    den = float(np.sum((y - y.mean()) ** 2)) if y.size else 0.0
    if den == 0.0 or np.all(y == y.flat[0]):
        raise DataError("ME undefined: the measured signal is constant (no variance)")
    return float(1.0 - np.sum((y - s) ** 2) / den)
