"""Parameters, provenance, TOML files, the symbolic plant's Jacobians, the glossary."""

import dataclasses
import re
from pathlib import Path

import control
import numpy as np
import pytest

import steerfeel as sf
from steerfeel.plant import PLANT_PARAMETERS, plant_parameter_vector, symbolic_plant
from steerfeel.simulation import simulate

ROOT = Path(__file__).resolve().parents[2]

# the names fixed by the model issue (API, files and tables use exactly these)
IDENTIFIED_NAMES = ("c_a", "I_arm", "k_r", "W", "V_e", "V_psi", "V_theta_a", "q_e", "t_s", "tau_vi", "tau_theta_a")
FIXED_NAMES = (
    "m",
    "I_z",
    "a",
    "b",
    "C_f",
    "C_r",
    "U",
    "G",
    "I_c",
    "I_sw",
    "k_t",
    "c_t",
    "k_sw",
    "c_sw",
    "tau_a1",
    "tau_a2",
    "k_a",
    "tau_r",
)


def test_names_and_metadata():
    assert sf.IDENTIFIED == IDENTIFIED_NAMES
    assert set(sf.FIXED) == set(FIXED_NAMES)
    for f in dataclasses.fields(sf.DriverParams):
        meta = f.metadata
        assert meta["unit"] and meta["description"] and meta["source"], f.name
    bounds = sf.default_bounds()
    p = sf.DriverParams()
    for name, (lo, hi) in bounds.items():
        assert lo < getattr(p, name) < hi, name
    # the suggested defaults of the model issue
    assert (p.c_a, p.I_arm, p.k_r, p.W, p.q_e, p.tau_vi, p.tau_theta_a) == (2.0, 0.1, 5.0, 6.0, 100.0, 0.205, 0.055)
    assert bounds["q_e"] == (0.01, 1000.0) and bounds["k_r"] == (0.0, 20.0)
    assert sf.trial(3).d == 0.03 and sf.trial(1).d == 0.0 and sf.trial(2).d == 0.0


def test_replace_and_validation():
    p = sf.DriverParams().replace(k_r=8.0)
    assert p.k_r == 8.0 and sf.DriverParams().k_r == 5.0
    with pytest.raises(sf.ParameterError, match="unknown parameter 'k_x'"):
        sf.DriverParams().replace(k_x=1.0)
    with pytest.raises(sf.ParameterError, match="'c_a' must be > 0"):
        sf.DriverParams(c_a=-1.0)
    with pytest.raises(sf.ParameterError, match="finite"):
        sf.DriverParams(W=float("nan"))
    with pytest.raises(sf.ParameterError):
        sf.default_bounds(c_a=(5.0, 1.0))
    assert sf.default_bounds(k_r=(0.0, 12.0))["k_r"] == (0.0, 12.0)


def test_toml_round_trip(tmp_path):
    p = sf.DriverParams(c_a=3.3, t_s=-0.25, tau_vi=0.1234567890123)
    path = tmp_path / "p.toml"
    sf.save_params(p, path, name="test")
    assert sf.load_params(path) == p
    assert not list(tmp_path.glob("*.tmp"))
    # partial file: missing keys from the defaults
    (tmp_path / "q.toml").write_text("[params]\nk_r = 7\n")
    assert sf.load_params(tmp_path / "q.toml") == sf.DriverParams(k_r=7.0)


@pytest.mark.parametrize(
    "text, message",
    [
        ("[params]\nk_x = 1\n", "unknown parameter 'k_x'"),
        ("[params]\nc_a = 'big'\n", "'c_a' must be a number"),
        ("[params]\nc_a = -2\n", "'c_a' must be > 0"),
        ("c_a = = 2\n", "not valid TOML"),
    ],
)
def test_toml_errors_are_one_line(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(sf.ParameterError) as exc:
        sf.load_params(path)
    msg = str(exc.value)
    assert "\n" not in msg and "bad.toml" in msg and message in msg


def test_table_lists_every_parameter():
    table = sf.DriverParams().table()
    for name in IDENTIFIED_NAMES + FIXED_NAMES:
        assert re.search(rf"^{re.escape(name)}\s", table, re.M), name
    assert "N m s/rad" in table


def test_parameter_sets_are_stable():
    for name, p in sf.PARAMETER_SETS.items():
        for n in (1, 2, 3):
            assert sf.DriverModel(p, sf.trial(n)).is_stable, (name, n)


def test_casadi_jacobians_match_finite_differences():
    # reference: central differences of the exported A, B, C, D (independent of CasADi's AD)
    f = symbolic_plant()
    p0 = plant_parameter_vector(sf.DriverParams(), 0.03)
    for name in "ABCD":
        J = np.array(f[f"{name}_jac"](p0))
        num = np.zeros_like(J)
        for i in range(len(p0)):
            h = 1e-6 * max(abs(p0[i]), 1e-3)
            pp, pm = p0.copy(), p0.copy()
            pp[i] += h
            pm[i] -= h
            idx = "ABCD".index(name)
            Mp = np.array(f["ABCD"](pp)[idx]).ravel(order="F")
            Mm = np.array(f["ABCD"](pm)[idx]).ravel(order="F")
            num[:, i] = (Mp - Mm) / (2 * h)
        scale = np.maximum(np.abs(J), 1.0)
        assert np.max(np.abs(J - num) / scale) < 1e-5, name
    assert f["parameter_names"] == PLANT_PARAMETERS


def test_discrete_plant_equals_python_control_zoh():
    # reference: python-control's c2d(..., 'zoh') of the continuous plant
    p, t = sf.DriverParams(), sf.trial(3)
    ref = control.c2d(sf.plant(p, t), t.dt, "zoh")
    Ad, Bd, C, D = sf.discrete_plant(p, t)
    np.testing.assert_allclose(Ad, ref.A, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Bd, ref.B, rtol=1e-9, atol=1e-12)


def test_internal_model_signals():
    p = sf.DriverParams()
    im1 = sf.internal_model(p, sf.trial(1))
    im2 = sf.internal_model(p, sf.trial(2))
    assert im1.input_labels == ["u", "w_T"] and im2.input_labels == ["u", "w_r"]
    assert im1.nstates == 12 and im2.nstates == 15 and im1.dt == 0.01
    assert im2.output_labels[:2] == ["e", "e_ts"]


def test_custom_trial_with_lateral_force_disturbance():
    # the plant keeps F_y and M_z; a trial that excites F_y adds its filter (w_F)
    t = sf.Trial(99, "lateral wind", 0.0, (sf.Disturbance("F_y", 800.0, (2.0,), (1.0, 2.0)),), duration=60.0)
    assert sf.internal_model(sf.DriverParams(), t).input_labels == ["u", "w_F"]
    rec = simulate(sf.DriverParams(), t, seed=3, noise=False)
    # design RMS of 2/(s+2) after ZOH at 0.01 s: a = exp(-0.02), b = 1 - a,
    # RMS = 800 b / sqrt(1 - a^2) = 80.0 N
    a = np.exp(-0.02)
    expected = 800.0 * (1 - a) / np.sqrt(1 - a * a)
    assert t.design_rms()["F_y"] == pytest.approx(expected, rel=1e-9)
    assert np.all(rec.r == 0) and np.std(rec.F_y) == pytest.approx(expected, rel=0.15)
    # the vehicle responds and the driver steers against it
    assert np.std(rec.y) > 1e-3 and np.std(rec.theta_sw) > 1e-3


def test_glossary_has_every_name():
    text = (ROOT / "docs" / "glossary.md").read_text()
    names = set(sf.SIGNALS) | set(sf.CLOSED_LOOP_OUTPUTS) | set(sf.CLOSED_LOOP_INPUTS)
    names |= {f.name for f in dataclasses.fields(sf.DriverParams)} | {"d", "dt", "W_T", "W_r", "w_T", "w_r"}
    missing = sorted(n for n in names if f"`{n}`" not in text)
    assert not missing, missing
