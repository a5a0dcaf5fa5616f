"""Every parameter set either gives a finite closed loop or a documented refusal (issue 12).

1,000 parameter sets drawn from the search bounds (log-uniform where the
identification searches in log coordinates, uniform otherwise) and 200
drawn from outside them (values from 1e-300 to 1e300, of both signs where a
sign is allowed, for one to three parameters at a time, the vehicle and
steering parameters included).  For each: ``DriverParams`` either refuses it
(a ParameterError naming the parameter and its valid range), or
``DriverModel`` builds; a model reported stable has finite matrices and
predicts finite values; an unstable or failed one says so (``status``,
``reason``) and ``predict`` raises ``UnstableClosedLoop``.  None is
reported stable with non-finite matrices.  Seeded; the trial is trial 3,
shortened to 20 s for speed (the closed loop does not depend on the
length).
"""

import math

import numpy as np

import steerfeel as sf
from steerfeel.parameters import PHYSICAL_RANGES

TRIAL = sf.trial(3, duration=20.0)
N_IN, N_OUT = 1000, 200


def _inside(rng):
    out = {}
    for name, (lo, hi) in sf.default_bounds().items():
        transform = sf.parameter_info(name)["transform"]
        if transform == "log":
            out[name] = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        else:
            out[name] = float(rng.uniform(lo, hi))
    return out


def _outside(rng):
    names = list(PHYSICAL_RANGES)
    out = {}
    for name in rng.choice(names, size=rng.integers(1, 4), replace=False):
        magnitude = 10.0 ** rng.uniform(-300, 300)
        sign = -1.0 if rng.random() < 0.2 else 1.0
        out[str(name)] = sign * magnitude
    return out


def _classify(values, r, T_d):
    try:
        p = sf.DriverParams().replace(**values)
    except sf.ParameterError as exc:
        assert "\n" not in str(exc) and "parameter '" in str(exc)
        return "refused"
    m = sf.DriverModel(p, TRIAL)
    if m.is_stable:
        A, B, C, D = m.matrices()
        assert all(np.isfinite(M).all() for M in (A, B, C, D)), values
        assert math.isfinite(m.spectral_radius) and m.spectral_radius < 1.0
        y = m.predict(r, T_d)["theta_sw"]
        assert np.isfinite(y).all(), values
        return "stable"
    assert m.status in ("unstable", "riccati_failed", "invalid") and m.reason, values
    try:
        m.predict(r, T_d)
    except sf.UnstableClosedLoop:
        return m.status
    raise AssertionError(f"an unstable model predicted: {values}")


def test_parameter_sets_inside_and_outside_the_bounds():
    rng = np.random.default_rng(20261216)
    dist = TRIAL.disturbance_signals(1)
    r, T_d = dist["r"], dist["T_d"]
    inside = [_classify(_inside(rng), r, T_d) for _ in range(N_IN)]
    outside = [_classify(_outside(rng), r, T_d) for _ in range(N_OUT)]
    assert inside.count("refused") == 0  # the bounds lie inside the valid ranges
    assert inside.count("stable") > 0.3 * N_IN  # most of the box is stable (tests/model/test_driver.py has the share)
    assert outside.count("refused") > 0.9 * N_OUT  # beyond the valid ranges nothing is simulated
