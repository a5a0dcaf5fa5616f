"""Tests of the continuous physical plant and the discrete internal model (steerfeel.plant).

References used below:

* steady-state cornering of the linear single-track vehicle: yaw-rate gain
  r_z / delta = U / (L + K U^2), understeer gradient
  K = m (b C_r - a C_f) / (L C_f C_r), L = a + b (e.g. Rajamani, *Vehicle
  Dynamics and Control*, 2nd ed., section 3.5; Gillespie, *Fundamentals of
  Vehicle Dynamics*, ch. 6); in steady cornering a_y = U r_z and the front
  axle carries F_yf = m a_y b / L;
* steering statics derived from the plant equations of issue 2 / Niu & Cole
  (2024) figure 4 with all rates zero: T_a = u (activation DC gain 1),
  T_t = k_a (theta_a - theta_sw) = T_a, k_t (theta_sw - theta_c) = T_t,
  k_t (theta_sw - theta_c) = k_sw theta_c + (d/G) F_yf, hence
  theta_c / u = 1 / (k_sw + d m U^2 b / (G^2 L (L + K U^2)));
* python-control (``StateSpace`` evaluation, ``dcgain``, ``c2d``) and scipy
  (``expm``) as independent numerical references.
"""

import control
import numpy as np
import pytest
import scipy.linalg

import steerfeel as sf
from steerfeel.plant import INPUTS, OUTPUTS, STATES

W_LOW = 1e-6  # rad/s: "static" evaluation frequency for outputs that do not see psi, y


def understeer_gradient(p):
    """K = m (b C_r - a C_f) / (L C_f C_r) [rad s^2/m] (Rajamani 2012, eq. 3.49 form)."""
    L = p.a + p.b
    return p.m * (p.b * p.C_r - p.a * p.C_f) / (L * p.C_f * p.C_r)


def low_freq_gain(sys, out, inp, w=W_LOW):
    """Frequency response of ``sys`` from ``inp`` to ``out`` at s = j w (python-control evaluation)."""
    H = np.asarray(sys(1j * w))
    return complex(H[OUTPUTS.index(out), INPUTS.index(inp)])


VEHICLES = [
    {},  # defaults: C_f = C_r, understeer because b > a
    {"U": 30.0, "C_f": 100e3, "C_r": 160e3},  # stronger understeer, higher speed
    {"U": 10.0, "C_f": 160e3, "C_r": 120e3, "a": 1.5, "b": 1.3},  # oversteer (K < 0), below critical speed
]


@pytest.mark.parametrize("d", [0.0, 0.03])
@pytest.mark.parametrize("veh", VEHICLES, ids=["default", "understeer", "oversteer"])
def test_yaw_rate_steady_state_gain(veh, d):
    """r_z / delta at DC equals U / (L + K U^2) (single-track steady cornering)."""
    p = sf.DriverParams().replace(**veh)
    tr = sf.trial(1, d=d)
    P = sf.plant(p, tr)
    L = p.a + p.b
    K = understeer_gradient(p)
    expected = p.U / (L + K * p.U**2)
    # delta = theta_c / G, so r_z/delta = G (r_z/u) / (theta_c/u) at low frequency
    g_r = low_freq_gain(P, "r_z", "u")
    g_c = low_freq_gain(P, "theta_c", "u")
    ratio = p.G * g_r / g_c
    assert abs(ratio.imag) < 1e-6 * abs(ratio)
    assert ratio.real == pytest.approx(expected, rel=1e-8)
    # steady cornering: a_y = U r_z, F_yf = m a_y b / L
    g_ay = low_freq_gain(P, "a_y", "u")
    g_F = low_freq_gain(P, "F_yf", "u")
    assert (g_ay / g_r).real == pytest.approx(p.U, rel=1e-8)
    assert (g_F / g_ay).real == pytest.approx(p.m * p.b / L, rel=1e-8)


def test_vehicle_subblock_dcgain_matches_formula():
    """Cross-check on the 9-state sub-plant without psi, y (python-control dcgain).

    psi and y feed no other state (their columns of A vanish outside their own
    rows), so deleting them leaves an exact sub-system whose dcgain is finite.
    """
    p = sf.DriverParams()
    P = sf.plant(p, sf.trial(3))
    A, B, C, D = (np.asarray(M) for M in control.ssdata(P))
    ipsi, iy = STATES.index("psi"), STATES.index("y")
    keep = [i for i in range(len(STATES)) if i not in (ipsi, iy)]
    assert np.all(A[np.ix_(keep, [ipsi, iy])] == 0.0)
    rows = [OUTPUTS.index("r_z"), OUTPUTS.index("theta_c")]
    sub = control.ss(
        A[np.ix_(keep, keep)], B[keep][:, [INPUTS.index("u")]], C[np.ix_(rows, keep)], D[rows][:, [INPUTS.index("u")]]
    )
    g = np.asarray(control.dcgain(sub)).ravel()
    L = p.a + p.b
    K = understeer_gradient(p)
    assert p.G * g[0] / g[1] == pytest.approx(p.U / (L + K * p.U**2), rel=1e-10)
    # the whole plant is not DC-finite: psi ~ 1/s and y ~ 1/s^2 times the yaw-rate gain
    # (why static gains are taken on r_z and theta_c only)
    w = W_LOW
    g_psi = low_freq_gain(P, "psi", "u", w)
    g_y = low_freq_gain(P, "y", "u", w)
    np.testing.assert_allclose(g_psi * (1j * w), g[0], rtol=1e-6)
    np.testing.assert_allclose(g_y * (1j * w) ** 2, p.U * g[0], rtol=1e-6)


@pytest.mark.parametrize("d", [0.0, 0.03])
@pytest.mark.parametrize("changes", [{}, {"c_a": 7.0, "I_arm": 0.3, "k_sw": 4.0, "U": 25.0}], ids=["default", "varied"])
def test_steering_statics(d, changes):
    """DC gains of the steering system with the muscle command held constant.

    theta_c/u = 1/(k_sw + d m U^2 b/(G^2 L (L + K U^2))), (theta_sw - theta_c)/u = 1/k_t,
    (theta_a - theta_sw)/u = 1/k_a and T_a/u = 1 (activation DC gain 1): statics of the
    plant equations of issue 2 (module docstring).  With d = 0 the aligning term vanishes.
    """
    p = sf.DriverParams().replace(**changes)
    P = sf.plant(p, sf.trial(1, d=d))
    L = p.a + p.b
    K = understeer_gradient(p)
    aligning = d * p.m * p.U**2 * p.b / (p.G**2 * L * (L + K * p.U**2))
    g_c = low_freq_gain(P, "theta_c", "u").real
    g_sw = low_freq_gain(P, "theta_sw", "u").real
    g_a = low_freq_gain(P, "theta_a", "u").real
    g_T = low_freq_gain(P, "T_a", "u").real
    assert g_c == pytest.approx(1.0 / (p.k_sw + aligning), rel=1e-8)
    assert g_sw - g_c == pytest.approx(1.0 / p.k_t, rel=1e-8)
    assert g_a - g_sw == pytest.approx(1.0 / p.k_a, rel=1e-8)
    assert g_T == pytest.approx(1.0, rel=1e-10)
    if d == 0.0:
        assert g_c == pytest.approx(1.0 / p.k_sw, rel=1e-10)
    else:
        # the aligning torque stiffens the column noticeably (8.8 N m/rad at the defaults)
        assert aligning > 1.0
        assert g_c < 0.9 / p.k_sw


@pytest.mark.parametrize("trial_no", [1, 3])
@pytest.mark.parametrize(
    "changes",
    [{}, {"c_a": 0.1, "I_arm": 0.5}, {"c_a": 20.0, "I_arm": 0.01}],
    ids=["default", "soft_heavy", "stiff_light"],
)
def test_passive_system_stable_except_integrators(trial_no, changes):
    """With u = 0 the plant's A has exactly two eigenvalues at 0 (psi, y); the rest have Re < 0."""
    p = sf.DriverParams().replace(**changes)
    A = np.asarray(sf.plant(p, sf.trial(trial_no)).A)
    ev = scipy.linalg.eigvals(A)
    order = np.argsort(np.abs(ev))
    zeros, rest = ev[order[:2]], ev[order[2:]]
    assert np.max(np.abs(zeros)) < 1e-9
    assert np.max(rest.real) < 0.0
    # the slowest passive mode is well separated from the integrators
    assert np.min(np.abs(rest)) > 0.1
    # the integrator eigenvectors are psi and y: their columns of A vanish except A[y, psi] = U
    ipsi, iy = STATES.index("psi"), STATES.index("y")
    assert np.count_nonzero(A[:, iy]) == 0
    assert np.flatnonzero(A[:, ipsi]).tolist() == [iy]
    assert A[iy, ipsi] == pytest.approx(p.U)


@pytest.mark.parametrize("trial_no", [1, 2, 3])
def test_internal_model_is_zoh_plant_with_zoh_filters(trial_no):
    """The internal model's plant block is the ZOH plant (python-control c2d) and its filter
    block reproduces the trial's discrete filter, inputs u and one w_* per excited disturbance."""
    p = sf.DriverParams()
    tr = sf.trial(trial_no)
    im = sf.internal_model(p, tr)
    P = sf.plant(p, tr)
    Pd = control.c2d(P, tr.dt, method="zoh")
    n = len(STATES)
    Ai, Bi, Ci, _ = (np.asarray(M) for M in control.ssdata(im))
    assert im.dt == tr.dt
    assert list(im.input_labels) == ["u", "w_T" if trial_no == 1 else "w_r"]
    assert list(im.output_labels) == list(OUTPUTS)
    np.testing.assert_allclose(Ai[:n, :n], np.asarray(Pd.A), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Bi[:n, 0], np.asarray(Pd.B)[:, INPUTS.index("u")], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(Ci[:, :n], np.asarray(P.C), rtol=0, atol=0)
    f = tr.discrete_filters()[0]
    nf = f["A"].shape[0]
    assert Ai.shape[0] == n + nf
    np.testing.assert_allclose(Ai[n:, n:], f["A"], rtol=0, atol=0)
    np.testing.assert_allclose(Bi[n:, 1], f["B"][:, 0] * f["std"], rtol=1e-14)
    # the filter output is held over the sample and enters through the ZOH input column
    col = INPUTS.index(f["input"])
    np.testing.assert_allclose(Ai[:n, n:], np.outer(np.asarray(Pd.B)[:, col], f["C"][0]), rtol=1e-10, atol=1e-14)
    if f["input"] == "r":  # e = y - r
        np.testing.assert_allclose(Ci[OUTPUTS.index("e"), n:], -f["C"][0], rtol=1e-14)
