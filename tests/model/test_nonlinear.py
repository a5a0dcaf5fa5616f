"""The driver alone, and the vehicle with saturating tyres it steers (steerfeel.nonlinear).

References: the closed loop of DriverModel (its own assembly, docs/model.md), which the driver system
fed back through the discrete plant must reproduce exactly; the exact ZOH plant, which the RK4
integration must approach at fourth order; Pacejka, Tire and Vehicle Dynamics (2012), section 4.3, for
the Magic Formula's slope at zero slip (B C D) and its peak (D).
"""

import math

import numpy as np
import pytest

import steerfeel as sf
from steerfeel.nonlinear import axle_loads, magic_formula_lateral_force, nonlinear_response
from steerfeel.plant import INPUTS, OUTPUTS, discrete_plant

CASES = [(sf.DriverParams(), 3), (sf.DriverParams(tau_r=0.004), 1), (sf.DriverParams(tau_vi=0.3, k_r=2.0), 2)]


@pytest.mark.parametrize("params, n", CASES)
def test_driver_system_fed_back_through_the_plant_is_the_closed_loop(params, n):
    # the driver (states [s, x-, q], inputs e, psi, theta_a, v, w; output u) around the discrete plant gives
    # DriverModel's closed-loop A and noise columns exactly, with and without a reflex line (tau_r < dt/2)
    m = sf.DriverModel(params, sf.trial(n))
    A, B, _, _ = m.matrices()
    drv = m.driver_system()
    Ap, Bp, Cp, Dp = discrete_plant(params, m.trial)
    zrows = [OUTPUTS.index(c) for c in ("e", "psi", "theta_a")]
    bu = Bp[:, [INPUTS.index("u")]]
    Bz, Bv, Bw = drv.B[:, :3], drv.B[:, 3:6], drv.B[:, 6:]
    ku = list(drv.output_labels).index("u")
    Dz, Dv, Dw = drv.D[[ku], :3], drv.D[[ku], 3:6], drv.D[[ku], 6:]
    A_fed = np.block([[Ap + bu @ Dz @ Cp[zrows], bu @ drv.C[[ku]]], [Bz @ Cp[zrows], drv.A]])
    assert np.array_equal(A_fed, A)
    npl = Ap.shape[0]
    noise_cols = [sf.CLOSED_LOOP_INPUTS.index(c) for c in ("v_e", "v_psi", "v_theta_a")]
    assert np.array_equal(np.vstack([bu @ Dv, Bv]), B[:, noise_cols])
    assert np.array_equal(np.vstack([bu @ Dw, Bw]), B[:, [sf.CLOSED_LOOP_INPUTS.index("w")]])
    assert drv.ninputs == 7 and list(drv.output_labels) == ["alpha", "alpha_rd", "u", "gamma"]
    assert drv.nstates == A.shape[0] - npl


def _inputs(trial, seed):
    d = trial.disturbance_signals(seed)
    rng = np.random.default_rng(seed)
    N = len(d["r"])
    noise = {"w": 0.5 * rng.standard_normal(N), "v_e": 0.05 * rng.standard_normal(N)}
    return {"r": d["r"], "T_d": d["T_d"], "F_y": 50.0 * rng.standard_normal(N)}, noise


def test_linear_tyres_and_the_exact_plant_step_reproduce_the_linear_loop():
    # the interconnection with the ZOH plant is the closed loop of DriverModel.response, noise and F_y included
    params, trial = sf.DriverParams(), sf.trial(3, duration=20.0)
    m = sf.DriverModel(params, trial)
    inputs, noise = _inputs(trial, 4)
    got = nonlinear_response(m, inputs, noise=noise, mu=math.inf, substeps=None)
    ref = m.response({**inputs, **noise})
    for name in ref:
        assert np.max(np.abs(got[name] - ref[name])) <= 1e-11 * np.max(np.abs(ref[name])), name


def test_rk4_approaches_the_exact_plant_step_at_fourth_order():
    # linear tyres integrated by RK4: the error against the exact ZOH map falls by about 2^4 = 16 per halving
    params, trial = sf.DriverParams(), sf.trial(2, duration=10.0)
    m = sf.DriverModel(params, trial)
    inputs, _ = _inputs(trial, 2)
    exact = nonlinear_response(m, inputs, mu=math.inf, substeps=None)["theta_sw"]
    errs = [np.max(np.abs(nonlinear_response(m, inputs, mu=math.inf, substeps=s)["theta_sw"] - exact)) for s in (1, 2)]
    assert errs[1] < 1e-6 * np.max(np.abs(exact))
    assert 8.0 < errs[0] / errs[1] < 32.0, errs


def test_magic_formula_has_the_cornering_stiffness_at_zero_slip_and_saturates():
    C_alpha, F_z = 8.0e4, 7.0e3
    h = 1e-7
    slope = (
        magic_formula_lateral_force(h, C_alpha=C_alpha, F_z=F_z)
        - magic_formula_lateral_force(-h, C_alpha=C_alpha, F_z=F_z)
    ) / (2 * h)
    assert slope == pytest.approx(C_alpha, rel=1e-8)
    alpha = np.linspace(-0.5, 0.5, 2001)
    F = magic_formula_lateral_force(alpha, C_alpha=C_alpha, F_z=F_z, mu=0.8)
    assert np.max(np.abs(F)) == pytest.approx(0.8 * F_z, rel=1e-6)  # the peak D = mu F_z
    np.testing.assert_allclose(F, -F[::-1], atol=1e-9)  # odd in the slip angle
    p = sf.DriverParams()
    f, r = axle_loads(m=p.m, a=p.a, b=p.b)
    assert f + r == pytest.approx(p.m * 9.81) and f * p.a == pytest.approx(r * p.b)


def test_saturating_tyres_move_the_response_more_on_less_grip():
    # at the paper's lateral accelerations (RMS about 0.9 m/s^2 in trial 3) dry-road tyres barely saturate;
    # on a low-friction road they do, and the handwheel angle departs further from the linear loop
    params, trial = sf.DriverParams(), sf.trial(3, duration=30.0)
    m = sf.DriverModel(params, trial)
    inputs, _ = _inputs(trial, 7)
    inputs = {k: v for k, v in inputs.items() if k != "F_y"}
    lin = nonlinear_response(m, inputs, mu=math.inf, substeps=None)["theta_sw"]
    rel = {}
    for mu in (1.0, 0.3):
        nl = nonlinear_response(m, inputs, mu=mu)["theta_sw"]
        rel[mu] = float(np.sqrt(np.mean((nl - lin) ** 2) / np.mean(lin**2)))
    assert 0.0 < rel[1.0] < 0.02 and rel[0.3] > 3.0 * rel[1.0], rel


def test_bad_options_are_refused():
    m = sf.DriverModel(sf.DriverParams(), sf.trial(3, duration=5.0))
    z = np.zeros(len(m.trial.disturbance_signals(0)["r"]))
    for kwargs, match in (
        ({"mu": 0.0}, "mu must be > 0"),
        ({"mu": 1.0, "substeps": None}, "needs linear tyres"),
        ({"substeps": 0}, "substeps must be"),
    ):
        with pytest.raises(sf.ParameterError, match=match):
            nonlinear_response(m, {"r": z, "T_d": z}, **kwargs)
    with pytest.raises(sf.ParameterError, match="unknown input 'x'"):
        nonlinear_response(m, {"r": z, "T_d": z, "x": z})
    with pytest.raises(sf.ParameterError, match="same length"):
        nonlinear_response(m, {"r": z, "T_d": z[:-1]})
    unstable = sf.DriverModel(
        sf.DriverParams(k_r=20.0, c_a=0.1, I_arm=0.01, tau_theta_a=0.15), sf.trial(1, duration=5.0)
    )
    with pytest.raises(sf.UnstableClosedLoop):
        nonlinear_response(unstable, {"r": z, "T_d": z})
