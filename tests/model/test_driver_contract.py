"""The driver-model contract (steerfeel.contract): both strands satisfy it, and a new model plugs in.

* The LQG closed loop (``"lqg"``) and the lane-change McRuer and Donges
  filters (``"mcruer"``, ``"mcruer1"``, ``"donges"``) are built through the
  registry, pass ``isinstance`` on the runtime-checkable protocol, and
  predict their named outputs, one value per input sample.
* A toy driver model defined here (a pure gain ``K`` and a delay ``tau`` on
  the path error, ``theta_sw(t) = K e(t - tau)``, the delay by linear
  interpolation so the cost is smooth in ``tau``) is registered, generates
  noise-free data, and is fitted through the generic engine (``Problem``
  and ``minimize``, GA then SLSQP) from its name alone.  The data are
  noise-free and the model is exactly identifiable (``e`` is a smooth
  multisine), so the least-squares optimum is the truth; the tolerance
  1e-4 relative is set by SLSQP's stopping rule on the cost (ftol 1e-10 on a
  cost of order 1 near the optimum gives parameter errors of order
  sqrt(1e-10) = 1e-5), with a margin of 10.
"""

import numpy as np
import pytest

import steerfeel as sf
import steerfeel.lanechange  # noqa: F401  (registers the lane-change models)
from identification.engine.optimize import minimize
from identification.engine.problem import Problem
from steerfeel.contract import DRIVER_MODELS, DriverModelProtocol, build_driver_model, register_driver_model

LANE_CHANGE = {
    "mcruer": {"b1": 0.5, "a1": 1.2, "a2": -0.4, "delay": 3},
    "mcruer1": {"b1": 0.5, "a1": 0.6, "delay": 2},
    "donges": {"a_lat": 0.5, "b_lat": 0.1, "K_psi": 1.0, "delay": 3},
}


def test_lqg_model_satisfies_the_contract():
    model = build_driver_model("lqg", sf.DriverParams(), sf.trial(3))
    assert isinstance(model, DriverModelProtocol) and isinstance(model, sf.DriverModel)
    assert model.is_stable
    assert set(model.input_names) >= {"r", "T_d"} and "theta_sw" in model.output_names
    n = 500
    t = np.arange(n) * sf.trial(3).dt
    out = model.predict(r=0.1 * np.sin(t), T_d=np.zeros(n), outputs=("theta_sw", "e"))
    assert set(out) == {"theta_sw", "e"} and all(v.shape == (n,) for v in out.values())
    # the contract's call is the model's own predict
    direct = sf.DriverModel(sf.DriverParams(), sf.trial(3)).predict(
        0.1 * np.sin(t), np.zeros(n), outputs=("theta_sw", "e")
    )
    for name in out:
        np.testing.assert_array_equal(out[name], direct[name])


@pytest.mark.parametrize("name", sorted(LANE_CHANGE))
def test_lane_change_models_satisfy_the_contract(name):
    model = build_driver_model(name, LANE_CHANGE[name], 0.01)
    assert isinstance(model, DriverModelProtocol)
    assert model.is_stable
    assert model.output_names == ("theta_sw",)
    assert model.input_names == (("error", "psi") if name == "donges" else ("error",))
    n = 200
    inputs = {k: np.sin(0.05 * np.arange(n)) for k in model.input_names}
    out = model.predict(**inputs)
    assert set(out) == {"theta_sw"} and out["theta_sw"].shape == (n,)
    assert np.all(out["theta_sw"][: LANE_CHANGE[name]["delay"]] == 0.0)  # from rest, delayed
    unstable = dict(LANE_CHANGE[name], **({"a_lat": 1.5} if name == "donges" else {"a1": 1.5}))
    if name == "mcruer":
        unstable["a2"] = 0.0
    assert not build_driver_model(name, unstable, 0.01).is_stable
    with pytest.raises(sf.ParameterError):
        model.predict(**inputs, bogus=np.zeros(n))


def test_unknown_and_duplicate_names_are_refused():
    with pytest.raises(sf.ParameterError, match="unknown driver model"):
        build_driver_model("no_such_model", {}, None)
    with pytest.raises(sf.ParameterError, match="already registered"):
        register_driver_model("lqg", lambda params, trial: None)
    assert DRIVER_MODELS["lqg"] is sf.DriverModel


# -- a new driver model: one class and one registration ---------------------------------------------------------

DT = 0.01


class GainDelay:
    """Toy driver: theta_sw(t) = K e(t - tau) [rad], K [rad/m], tau [s]; trial = sample period [s]."""

    input_names = ("e",)
    output_names = ("theta_sw",)

    def __init__(self, params, trial):
        self.K = float(params["K"])
        self.tau = float(params["tau"])
        self.dt = float(trial)
        self.is_stable = True

    def predict(self, *, outputs=("theta_sw",), **inputs):
        e = np.asarray(inputs["e"], float)
        t = np.arange(e.size) * self.dt
        return {"theta_sw": self.K * np.interp(t - self.tau, t, e, left=0.0)}


class ToyCost:
    """Mean squared theta_sw error of a registered model, built by name (module level: picklable)."""

    def __init__(self, name, e, theta_sw):
        self.name, self.e, self.theta_sw = name, e, theta_sw

    def __call__(self, values):
        model = build_driver_model(self.name, values, DT)
        sim = model.predict(e=self.e)["theta_sw"]
        return float(np.mean((sim - self.theta_sw) ** 2) / np.mean(self.theta_sw**2))


def test_a_registered_toy_model_is_fitted_by_the_generic_engine():
    if "toy_gain_delay" not in DRIVER_MODELS:
        register_driver_model("toy_gain_delay", GainDelay)
    truth = {"K": 2.5, "tau": 0.23}
    t = np.arange(0.0, 20.0, DT)
    e = sum(a * np.sin(2 * np.pi * f * t + p) for a, f, p in ((0.1, 0.11, 0.0), (0.05, 0.37, 1.0), (0.03, 0.83, 2.0)))
    theta = build_driver_model("toy_gain_delay", truth, DT).predict(e=e)["theta_sw"]
    problem = Problem(
        ("K", "tau"), [0.1, 0.0], [10.0, 1.0], transforms={"K": "log"}, objective=ToyCost("toy_gain_delay", e, theta)
    )
    fit = minimize(problem, seed=1, pop_size=20, n_gen=10, n_refine=2)
    assert fit.x["K"] == pytest.approx(truth["K"], rel=1e-4)
    assert fit.x["tau"] == pytest.approx(truth["tau"], rel=1e-4)
    assert fit.fun < 1e-8
