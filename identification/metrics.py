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

__all__ = ["vaf", "model_efficiency"]


def _pair(measured, simulated):
    y = np.asarray(measured, float)
    s = np.asarray(simulated, float)
    if y.shape != s.shape:
        raise ValueError(f"measured and simulated differ in shape: {y.shape} vs {s.shape}")
    return y, s


def vaf(measured, simulated) -> float:
    """Variance accounted for [%], exactly eq. (4) of [1]_ (not mean-removed).

    ``VAF = (1 - sum (sim - exp)^2 / sum exp^2) * 100``.
    """
    y, s = _pair(measured, simulated)
    return float((1.0 - np.sum((s - y) ** 2) / np.sum(y**2)) * 100.0)


def model_efficiency(measured, simulated) -> float:
    """Model efficiency ME [-] (Nash-Sutcliffe, mean-removed) [2]_.

    ``ME = 1 - sum (exp - sim)^2 / sum (exp - mean(exp))^2``.
    """
    y, s = _pair(measured, simulated)
    return float(1.0 - np.sum((y - s) ** 2) / np.sum((y - y.mean()) ** 2))
