"""Tests of the fractional sensory delays (steerfeel.delays) and of the model's continuity in them.

Reference: the Catmull-Rom (cubic Hermite, tangents (p_{i+1} - p_{i-1})/2)
interpolation weights of issue 2, section 5:
c_0 = (-f + 2f^2 - f^3)/2, c_1 = (2 - 5f^2 + 3f^3)/2, c_2 = (f + 4f^2 - 3f^3)/2,
c_3 = (f^3 - f^2)/2 on z(k-n+1), z(k-n), z(k-n-1), z(k-n-2), tau = (n + f) dt.
Catmull-Rom interpolation is a C1 spline with quadratic precision (Catmull &
Rom 1974; Keys 1981 for the a = -1/2 cubic convolution kernel, which is the
same kernel), so the delayed signal, and every model output built on it, is
continuously differentiable in tau, also at multiples of dt.
"""

import numpy as np
import pytest

import steerfeel as sf
from steerfeel.delays import catmull_rom_coefficients, fractional_delay

DT = 0.01


def expected_coefficients(f):
    """Weights of issue 2 section 5, written out independently."""
    return np.array(
        [(-f + 2 * f**2 - f**3) / 2, (2 - 5 * f**2 + 3 * f**3) / 2, (f + 4 * f**2 - 3 * f**3) / 2, (f**3 - f**2) / 2]
    )


@pytest.mark.parametrize("tau", [0.02, 0.0234, 0.05, 0.055, 0.2, 0.205, 0.333, 0.4999])
def test_split_and_coefficients(tau):
    """tau = (n + f) dt, n = floor(tau/dt + 1e-9) >= 2, the issue's weights, summing to 1."""
    d = fractional_delay(tau, DT)
    n = int(np.floor(tau / DT + 1e-9))
    assert d.n == n and d.n >= 2
    assert 0.0 <= d.f < 1.0
    assert (d.n + d.f) * DT == pytest.approx(tau, abs=1e-12)
    np.testing.assert_allclose(d.coefficients, expected_coefficients(d.f), rtol=0, atol=1e-15)
    assert d.coefficients.sum() == pytest.approx(1.0, abs=1e-15)
    # tap-line weights over z(k-1) ... z(k-n-2): the four weights at z(k-n+1) ... z(k-n-2)
    w = d.tap_weights()
    assert w.size == n + 2
    np.testing.assert_allclose(w[n - 2 : n + 2], d.coefficients, rtol=0, atol=0)
    assert np.count_nonzero(w[: n - 2]) == 0


@pytest.mark.parametrize("tau", [0.02, 0.05, 0.2, 0.3])
def test_on_grid_is_pure_delay(tau):
    """f = 0: the weights are (0, 1, 0, 0), i.e. z_d(k) = z(k - n) exactly."""
    d = fractional_delay(tau, DT)
    assert d.f == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(d.coefficients, [0.0, 1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(catmull_rom_coefficients(0.0), [0.0, 1.0, 0.0, 0.0], atol=0)


@pytest.mark.parametrize("f", [0.0, 0.1, 0.37, 0.5, 0.8, 0.999])
def test_quadratic_precision(f):
    """Catmull-Rom reproduces polynomials up to degree 2 exactly: for z(j) = p(j) the delayed
    value is p(-n - f) (offsets +1, 0, -1, -2 relative to k - n)."""
    c = catmull_rom_coefficients(f)
    offsets = np.array([1.0, 0.0, -1.0, -2.0])
    for p in ([1.0], [1.0, 0.0], [1.0, 0.0, 0.0], [0.3, -2.0, 5.0]):
        assert c @ np.polyval(p, offsets) == pytest.approx(np.polyval(p, -f), abs=1e-13)


def test_weights_are_c1_across_the_grid():
    """As f -> 1 the weights and their f-derivative tend to those at f = 0 shifted by one tap,
    so the tap-line weights are C1 in tau at multiples of dt (analytic limit of the formulas)."""
    c = catmull_rom_coefficients
    h = 1e-7
    below = c(1.0 - h)  # taps z(k-n+1)..z(k-n-2) with n samples
    above = c(0.0)  # n+1 samples: taps z(k-n)..z(k-n-3)
    shifted = np.concatenate([[0.0], above[:3]])  # expressed on the n-sample tap positions
    assert above[3] == 0.0
    np.testing.assert_allclose(below, shifted, atol=1e-6)
    d_below = (c(1.0 - h) - c(1.0 - 2 * h)) / h
    d_above = (c(2 * h) - c(h)) / h
    np.testing.assert_allclose(d_below, np.concatenate([[0.0], d_above[:3]]), atol=1e-5)
    assert d_above[3] == pytest.approx(0.0, abs=1e-5)


@pytest.mark.parametrize("tau", [0.0, 0.005, 0.0199, 0.019999999, -0.1])
def test_too_short_delay_is_refused(tau):
    """A delay shorter than 2 dt is refused with a one-line ParameterError."""
    with pytest.raises(sf.ParameterError) as exc:
        fractional_delay(tau, DT, name="tau_vi")
    msg = str(exc.value)
    assert "\n" not in msg and "tau_vi" in msg


@pytest.mark.parametrize("tau", [float("nan"), float("inf")])
def test_non_finite_delay_is_refused(tau):
    """A non-finite delay is refused with a one-line ParameterError (not a bare
    ValueError/OverflowError from math.floor)."""
    with pytest.raises(sf.ParameterError) as exc:
        fractional_delay(tau, DT, name="tau_vi")
    assert "\n" not in str(exc.value) and "tau_vi" in str(exc.value)


@pytest.mark.parametrize("name", ["tau_vi", "tau_theta_a"])
def test_driver_refuses_short_delay(name):
    """The driver model refuses tau < 2 dt with one line naming the parameter."""
    with pytest.raises(sf.ParameterError) as exc:
        sf.DriverModel(sf.DriverParams().replace(**{name: 0.015}), sf.trial(1))
    msg = str(exc.value)
    assert "\n" not in msg and name in msg and "2 samples" in msg
    # exactly 2 dt is allowed
    assert sf.DriverModel(sf.DriverParams().replace(**{name: 0.02}), sf.trial(1)).is_stable


def _theta_sw(trial, dist, **changes):
    p = sf.DriverParams().replace(**changes)
    return sf.DriverModel(p, trial).predict(dist["r"], dist["T_d"])["theta_sw"]


CASES = [
    (1, "tau_vi", 0.2),
    (1, "tau_theta_a", 0.05),
    (2, "tau_vi", 0.2),
    (2, "tau_theta_a", 0.05),
    (1, "tau_vi", 0.205),
    (2, "tau_theta_a", 0.055),  # off the grid, for comparison
]


@pytest.mark.parametrize("trial_no,name,tau", CASES)
def test_prediction_c1_in_delays(trial_no, name, tau):
    """Predicted theta_sw and its derivative in tau_vi / tau_theta_a are continuous across
    multiples of dt: forward and backward differences agree at tau on the grid.

    With a C1 output the two one-sided quotients differ by O(h) (h times the second derivative,
    of order h/dt relative), here < 1e-3 at h = 1e-5 s; linear interpolation would put a kink
    at the grid point and make them differ by O(1).
    """
    tr = sf.trial(trial_no, duration=60.0)
    dist = tr.disturbance_signals(3)
    h = 1e-5
    on_grid = abs(tau / DT - round(tau / DT)) < 1e-9
    if on_grid:  # the two sides really use different whole-sample splits n
        assert fractional_delay(tau + h, DT).n == fractional_delay(tau, DT).n
        assert fractional_delay(tau - h, DT).n == fractional_delay(tau, DT).n - 1
    y0 = _theta_sw(tr, dist, **{name: tau})
    yp = _theta_sw(tr, dist, **{name: tau + h})
    ym = _theta_sw(tr, dist, **{name: tau - h})
    assert np.all(np.isfinite(y0))
    fwd = (yp - y0) / h
    bwd = (y0 - ym) / h
    assert np.linalg.norm(fwd) > 0.0
    assert np.linalg.norm(fwd - bwd) / np.linalg.norm(fwd) < 1e-3
    # the values are continuous: the jump over 2h is O(h), bounded by the derivative
    assert np.max(np.abs(yp - ym)) <= 1.01 * 2 * h * np.max(np.abs(0.5 * (fwd + bwd))) + 1e-12
