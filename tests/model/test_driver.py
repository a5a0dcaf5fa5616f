"""Tests of the closed LQG driver loop (steerfeel.driver) against independent references.

References:

* python-control ``dlqr`` (LQR gain) and ``scipy.linalg.solve_discrete_are``
  (Kalman a-priori covariance P, gain in the filter / a-posteriori form
  L = P C'(C P C' + R_v)^-1, Simon, *Optimal State Estimation*, 2006, eq. 7.25
  together with x^(k) = x^-(k) + L (z(k) - C x^-(k)));
* the conventions of issue 2 section 5 (docs/model.md), re-implemented here as
  a plain sample-by-sample recursion of the driver's equations;
* the separation principle of LQG control (e.g. Anderson & Moore, *Optimal
  Control: Linear Quadratic Methods*, section 8.2): without the reflex the
  closed-loop poles are those of the regulator A - BK and of the estimator
  error dynamics (I - L C) A;
* ``scipy.linalg.eigvals`` / ``scipy.signal.dlsim`` on the closed-loop matrices;
* Monte Carlo: the sample variance of a stationary Gaussian process over N
  samples has relative standard error sqrt((2/N) sum_k rho_k^2) (Bartlett 1946),
  rho_k its autocorrelation, computed here from the closed loop itself.
"""

import math

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import steerfeel as sf
from steerfeel.plant import INPUTS, OUTPUTS
from steerfeel.simulation import simulate

OUT = sf.CLOSED_LOOP_OUTPUTS
CHANNELS = ("e", "psi", "theta_a")
UNSTABLE = dict(k_r=20.0, c_a=0.1, I_arm=0.01, tau_theta_a=0.15)  # unstable in trial 1


# ----------------------------------------------------------------------------
# stability and poles
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_closed_loop_stable_at_defaults(model, n):
    """Stable at the defaults in every trial; spectral_radius = max |eig(A_cl)| (scipy eigvals)."""
    m = model(trial=n)
    assert m.is_stable and m.status == "stable" and m.reason == ""
    A = m.matrices()[0]
    rho = np.max(np.abs(scipy.linalg.eigvals(A)))
    assert rho < 1.0
    assert m.spectral_radius == pytest.approx(rho, abs=1e-9)
    cl = m.closed_loop()
    assert list(cl.input_labels) == list(sf.CLOSED_LOOP_INPUTS)
    assert list(cl.input_labels)[:6] == ["r", "T_d", "w", "v_e", "v_psi", "v_theta_a"]
    for name in ("theta_sw", "e", "psi", "theta_a", "T_a", "alpha", "y"):
        assert name in cl.output_labels
    assert cl.dt == 0.01 and cl.nstates == A.shape[0]


def _power_sums(A, poles, kmax):
    """(trace(A^k), sum p^k) for k = 1..kmax: equal power sums <=> equal eigenvalue multisets
    (Newton's identities); unlike individual eigenvalues they are well conditioned."""
    tr, ps = [], []
    Ak = np.eye(A.shape[0])
    for k in range(1, kmax + 1):
        Ak = Ak @ A
        tr.append(np.trace(Ak))
        ps.append(np.sum(poles**k))
    return np.array(tr), np.array(ps)


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("k_r", [5.0, 15.0, 0.0])
def test_block_poles_equal_full_eigenvalues(model, match_eigenvalues, n, k_r):
    """DriverModel.poles() (block decomposition) equal the eigenvalues of the full closed-loop A.

    Every pole with |z| > 0.35 matches one-to-one within 1e-6 (Hungarian matching).  Below that
    the comparison of individual eigenvalues is meaningless: the tap lines are shift registers,
    i.e. nilpotent Jordan blocks of size up to 22, whose zero eigenvalues any eigen-solver
    scatters onto a circle of radius ~ eps^(1/22) ~ 0.2 (observed up to 0.29, in the full matrix
    and in the blocks alike).  The whole multiset, the scattered part included, is compared
    through the power sums trace(A^k) = sum_i p_i^k, k = 1..30, to 1e-9 relative.
    """
    m = model(sf.DriverParams(k_r=k_r), n)
    A = m.matrices()[0]
    full = scipy.linalg.eigvals(A)
    block = m.poles()
    assert block.size == A.shape[0]
    cut = 0.35
    a = full[np.abs(full) > cut]
    b = block[np.abs(block) > cut]
    assert a.size == b.size and a.size >= 20
    assert match_eigenvalues(a, b) < 1e-6
    tr, ps = _power_sums(A, block, 30)
    scale = np.array([np.sum(np.abs(block) ** k) for k in range(1, 31)])
    np.testing.assert_allclose(ps.imag, 0.0, atol=1e-12 * scale.max())
    assert np.max(np.abs(tr - ps.real) / scale) < 1e-9


def test_unstable_loop_reported_cleanly(model):
    """A destabilising reflex (k_r = 20 with c_a = 0.1, I_arm = 0.01, tau_theta_a = 0.15) is a
    legal outcome: is_stable False, spectral radius > 1 (also of the full A), and predict,
    response and noise_covariance raise UnstableClosedLoop with one line; the matrices remain."""
    m = model(sf.DriverParams(**UNSTABLE), 1)
    assert not m.is_stable and m.status == "unstable"
    rho = np.max(np.abs(scipy.linalg.eigvals(m.matrices()[0])))
    assert m.spectral_radius > 1.0
    assert m.spectral_radius == pytest.approx(rho, abs=1e-9)
    z = np.zeros(100)
    for call in (lambda: m.predict(z, z), lambda: m.response({"w": z}), m.noise_covariance):
        with pytest.raises(sf.UnstableClosedLoop) as exc:
            call()
        assert "\n" not in str(exc.value) and "unstable" in str(exc.value)
        assert exc.value.spectral_radius == m.spectral_radius
    assert m.closed_loop().nstates == m.matrices()[0].shape[0]


@pytest.mark.parametrize(
    "params, n",
    [(sf.DriverParams(), 2), (sf.DriverParams(tau_vi=0.3, k_r=2.0), 3), (sf.DriverParams(**UNSTABLE), 1)],
)
def test_renoised_is_a_fresh_build_bit_for_bit(params, n):
    """DriverModel.renoised reuses the plant, internal model, taps and LQR gain, which do not depend on
    the noise stds: the loop, the gains, the poles and the status must be those of a fresh build,
    exactly (the same operations on the same inputs), for several std changes, an unstable loop too."""
    trial = sf.trial(n)
    base = sf.DriverModel(params, trial)
    for stds in (
        {"W": 2.0 * params.W},
        {"V_e": 0.1 * params.V_e, "V_psi": 10.0 * params.V_psi, "V_theta_a": 3.0 * params.V_theta_a},
        {"W": 1e-6, "V_theta_a": 1e2},
        {},
    ):
        new = base.renoised(**stds)
        fresh = sf.DriverModel(params.replace(**stds), trial)
        assert new.params == fresh.params
        assert (new.status, new.reason, new.spectral_radius) == (fresh.status, fresh.reason, fresh.spectral_radius)
        for a, b in zip(new.matrices(), fresh.matrices()):
            assert np.array_equal(a, b)
        assert np.array_equal(new.kalman_gain, fresh.kalman_gain)
        assert np.array_equal(new.lqr_gain, fresh.lqr_gain)
        assert np.array_equal(new.poles(), fresh.poles())
    # the model it came from is untouched
    assert base.params == params
    assert np.array_equal(base.matrices()[0], sf.DriverModel(params, trial).matrices()[0])
    with pytest.raises(sf.ParameterError, match="c_a not a noise std"):
        base.renoised(c_a=2.0)


@pytest.mark.parametrize("full_size", [True, False])
def test_riccati_problems_give_the_gains_by_scipy(model, full_size):
    """The exported Riccati equations (for solvers outside steerfeel, benchmarks/bench_octave.py) reproduce
    the loop's gains when solved independently by scipy.linalg.solve_discrete_are: the LQR gain (zero on
    the taps at full size) and the Kalman filter gain from the covariance, which kalman_covariance returns."""
    m = model(sf.DriverParams(tau_vi=0.3), 3)
    probs = m.riccati_problems(full_size=full_size)
    A, B, Q, R = probs["lqr"]
    X = scipy.linalg.solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)
    ni = m.n_internal
    assert K.shape[1] == (m.n_augmented if full_size else ni)
    np.testing.assert_allclose(K[:, :ni], m.lqr_gain, rtol=1e-9, atol=1e-12 * np.abs(m.lqr_gain).max())
    assert np.abs(K[:, ni:]).max(initial=0.0) < 1e-9 * np.abs(m.lqr_gain).max()
    A, B, Q, R = probs["kalman"]
    P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    np.testing.assert_allclose(m.kalman_covariance, P, rtol=0, atol=1e-8 * np.abs(P).max())
    Ca = B.T
    L = P @ Ca.T @ np.linalg.inv(Ca @ P @ Ca.T + R)
    np.testing.assert_allclose(m.kalman_gain, L, rtol=0, atol=1e-7 * np.abs(L).max())


BOUNDS = sf.default_bounds()


def _param_strategy(name):
    lo, hi = BOUNDS[name]
    if lo > 0:  # log-uniform for the positive parameters
        return st.floats(math.log(lo), math.log(hi)).map(lambda v: min(max(math.exp(v), lo), hi))
    return st.floats(lo, hi)  # k_r in [0, 20], t_s in [-1, 2]: uniform


_TRIALS_HYP = {n: sf.trial(n, duration=30.0) for n in (1, 3)}
_DIST_HYP = {n: t.disturbance_signals(1) for n, t in _TRIALS_HYP.items()}


def _check_outcome(params, n):
    """One draw: stable -> finite prediction; unstable -> one-line UnstableClosedLoop."""
    tr = _TRIALS_HYP[n]
    d = _DIST_HYP[n]
    m = sf.DriverModel(params, tr)  # never raises for parameters inside the box
    assert m.status in ("stable", "unstable", "riccati_failed")
    if m.status != "riccati_failed":
        rho = np.max(np.abs(scipy.linalg.eigvals(m.matrices()[0])))
        assert m.spectral_radius == pytest.approx(rho, abs=1e-6)
    if m.is_stable:
        assert m.spectral_radius < 1.0
        y = m.predict(d["r"], d["T_d"], outputs=("theta_sw", "e", "alpha"))
        for v in y.values():
            assert np.all(np.isfinite(v))
    else:
        assert m.spectral_radius >= 1.0 and not math.isnan(m.spectral_radius)
        with pytest.raises(sf.UnstableClosedLoop) as exc:
            m.predict(d["r"], d["T_d"])
        msg = str(exc.value)
        assert msg and "\n" not in msg
        assert exc.value.spectral_radius >= 1.0
    return m


@settings(max_examples=200, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.fixed_dictionaries({name: _param_strategy(name) for name in sf.IDENTIFIED}))
def test_instability_detected_and_reported_over_bounds_box(values):
    """Hypothesis, >= 200 draws over the default bounds box (log-uniform for the positive
    parameters, uniform for k_r and t_s), trials 1 and 3: either stable with a finite
    prediction, or not stable and predict raises UnstableClosedLoop with a one-line message and
    spectral radius >= 1 (checked against the eigenvalues of the full closed-loop matrix); never
    NaN, never another exception."""
    p = sf.DriverParams(**values)
    for n in (1, 3):
        _check_outcome(p, n)


def _draw(rng):
    out = {}
    for name, (lo, hi) in BOUNDS.items():
        out[name] = math.exp(rng.uniform(math.log(lo), math.log(hi))) if lo > 0 else rng.uniform(lo, hi)
    return out


@pytest.mark.slow
def test_stable_share_over_bounds_box(capsys):
    """Stable share over 400 seeded draws of the bounds box (distribution as the property test),
    trials 1 and 3, printed for docs (run with -s); each draw is also checked as in the property
    test.  The share must be strictly between 0 and 1: the box contains unstable reflex gains."""
    rng = np.random.default_rng(20240)
    n_draws = 400
    counts = {
        1: {"stable": 0, "unstable": 0, "riccati_failed": 0},
        3: {"stable": 0, "unstable": 0, "riccati_failed": 0},
    }
    unstable_kr = []
    for _ in range(n_draws):
        values = _draw(rng)
        p = sf.DriverParams(**values)
        for n in (1, 3):
            m = _check_outcome(p, n)
            counts[n][m.status] += 1
            if not m.is_stable:
                unstable_kr.append(values["k_r"])
    lines = []
    for n in (1, 3):
        share = counts[n]["stable"] / n_draws
        se = math.sqrt(share * (1 - share) / n_draws)
        lines.append(f"stable share, trial {n}: {share:.4f} +- {se:.4f} ({counts[n]} of {n_draws} draws)")
        assert 0.0 < share < 1.0
    lines.append(f"k_r of unstable draws: min {min(unstable_kr):.2f}, median {np.median(unstable_kr):.2f}")
    with capsys.disabled():
        print("\n" + "\n".join(lines))


# ----------------------------------------------------------------------------
# gains
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize(
    "changes", [{}, {"q_e": 1000.0, "t_s": 1.2}, {"q_e": 0.05, "t_s": -0.5}], ids=["default", "q1000", "q0.05"]
)
def test_lqr_gain_equals_control_dlqr(model, rel_err, n, changes):
    """LQR gain = control.dlqr on the delay-free internal model, Q = q_e c_ts' c_ts, R = 1."""
    p = sf.DriverParams().replace(**changes)
    m = model(p, n)
    im = sf.internal_model(p, sf.trial(n))
    A, B, C, _ = (np.asarray(M) for M in control.ssdata(im))
    c_ts = C[list(im.output_labels).index("e_ts")][None, :]
    Bu = B[:, [list(im.input_labels).index("u")]]
    K, _, _ = control.dlqr(A, Bu, p.q_e * (c_ts.T @ c_ts), np.eye(1))
    assert m.lqr_gain.shape == K.shape
    assert rel_err(m.lqr_gain, K) < 1e-8


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("changes", [{}, {"V_e": 1.0, "V_psi": 1e-4, "W": 0.01}], ids=["default", "varied"])
def test_kalman_gain_equals_independent_dare(model, rel_err, n, changes):
    """Kalman gain = P Ca'(Ca P Ca' + Rv)^-1 (filter form), P = scipy solve_discrete_are(Aa', Ca',
    Ga Ga', Rv); and Aa, Ga, Rv are built from the internal model as issue 2 prescribes."""
    p = sf.DriverParams().replace(**changes)
    m = model(p, n)
    Aa, Ca, Ga, Rv = m._Aa, m._Ca, m._Ga, m._Rv
    P = scipy.linalg.solve_discrete_are(Aa.T, Ca.T, Ga @ Ga.T, Rv)
    L = P @ Ca.T @ np.linalg.inv(Ca @ P @ Ca.T + Rv)
    assert rel_err(m.kalman_gain, L) < 1e-6
    # structure: internal model block, process noise W on u plus the unit disturbance noises
    im = sf.internal_model(p, sf.trial(n))
    A, B, _, _ = (np.asarray(M) for M in control.ssdata(im))
    ni = A.shape[0]
    np.testing.assert_array_equal(Aa[:ni, :ni], A)
    Qn = Ga @ Ga.T
    np.testing.assert_allclose(
        Qn[:ni, :ni],
        p.W**2 * np.outer(B[:, 0], B[:, 0]) + B[:, 1:] @ B[:, 1:].T,
        rtol=1e-12,
        atol=1e-14 * np.abs(Qn).max(),
    )
    assert np.count_nonzero(Qn[ni:, :]) == 0
    np.testing.assert_array_equal(Rv, np.diag([p.V_e**2, p.V_psi**2, p.V_theta_a**2]))


@pytest.mark.parametrize("n", [1, 2, 3])
def test_separation_principle_without_reflex(model, match_eigenvalues, n):
    """k_r = 0, default delays: the closed-loop poles with |z| > 0.7 are exactly those of the plant
    part of A - BK (eig(Ap - Bp_u K[:, :11])) and of the error dynamics (I - L Ca) Aa."""
    m = model(sf.DriverParams(k_r=0.0), n)
    full = scipy.linalg.eigvals(m.matrices()[0])
    bu = m._Bp[:, [INPUTS.index("u")]]
    ctrl = scipy.linalg.eigvals(m._Ap - bu @ m.lqr_gain[:, :11])
    na = m._Aa.shape[0]
    err = scipy.linalg.eigvals((np.eye(na) - m.kalman_gain @ m._Ca) @ m._Aa)
    union = np.concatenate([ctrl, err])
    a = full[np.abs(full) > 0.7]
    b = union[np.abs(union) > 0.7]
    assert a.size == b.size and a.size >= 15
    assert match_eigenvalues(a, b) < 1e-6
    # the disturbance-filter modes are not closed-loop poles of the plant part (external inputs):
    # the regulator block has 11 poles, all strictly inside the unit circle
    assert ctrl.size == 11 and np.max(np.abs(ctrl)) < 1.0


# ----------------------------------------------------------------------------
# responses
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3])
def test_predict_equals_simulation_and_dlsim(model, rel_err, n):
    """predict == simulate(noise=False) == scipy.signal.dlsim on the closed-loop matrices."""
    p = sf.DriverParams()
    tr = sf.trial(n)
    m = model(p, n)
    seed = 11
    dist = tr.disturbance_signals(seed)
    y = m.predict(dist["r"], dist["T_d"])["theta_sw"]
    data = simulate(p, tr, seed=seed, noise=False)
    np.testing.assert_array_equal(data["r"], dist["r"])
    np.testing.assert_array_equal(data["T_d"], dist["T_d"])
    assert rel_err(data["theta_sw"], y) < 1e-8
    A, B, C, D = m.matrices()
    i = OUT.index("theta_sw")
    j = [sf.CLOSED_LOOP_INPUTS.index("r"), sf.CLOSED_LOOP_INPUTS.index("T_d")]
    _, yd, _ = scipy.signal.dlsim((A, B[:, j], C[[i]], D[[i]][:, j], tr.dt), np.column_stack([dist["r"], dist["T_d"]]))
    assert rel_err(y, yd[:, 0]) < 1e-8
    assert rel_err(data["theta_sw"], yd[:, 0]) < 1e-8
    assert np.sqrt(np.mean(y**2)) > 0.05  # a real response, not zeros


def _independent_recursion(p, tr, inputs):
    """The driver of issue 2 section 5, sample by sample, built without steerfeel.driver.

    Plant: ZOH (python-control c2d) of steerfeel.plant.  Internal model: steerfeel.internal_model.
    Delays: Catmull-Rom weights on the undelayed history z(k-n+1) ... z(k-n-2).  LQR gain from
    control.dlqr; Kalman filter (a-posteriori form) on the internal model augmented with tap
    lines, gain from scipy solve_discrete_are; time update driven by alpha only (efference copy);
    reflex on the a-posteriori theta_a estimate minus the plant's own theta_a, delayed n_r samples.
    """
    dt = tr.dt
    P = control.c2d(sf.plant(p, tr), dt, "zoh")
    Ap, Bp, Cp, Dp = (np.asarray(M) for M in control.ssdata(P))
    im = sf.internal_model(p, tr)
    Ai, Bi, Ci, _ = (np.asarray(M) for M in control.ssdata(im))
    ni = Ai.shape[0]
    zrows = [OUTPUTS.index(c) for c in CHANNELS]
    c_ts = Ci[OUTPUTS.index("e_ts")][None, :]
    K, _, _ = control.dlqr(Ai, Bi[:, [0]], p.q_e * (c_ts.T @ c_ts), np.eye(1))

    def split(tau):
        n = math.floor(tau / dt + 1e-9)
        f = min(max(tau / dt - n, 0.0), 1.0 - 1e-12)
        c = np.array(
            [
                (-f + 2 * f**2 - f**3) / 2,
                (2 - 5 * f**2 + 3 * f**3) / 2,
                (f + 4 * f**2 - 3 * f**3) / 2,
                (f**3 - f**2) / 2,
            ]
        )
        return n, c

    delays = [split(p.tau_vi), split(p.tau_vi), split(p.tau_theta_a)]
    # augmented internal model: per channel a tap line s_j(k) = z(k - j), j = 1 .. n + 2
    sizes = [n + 2 for n, _ in delays]
    na = ni + sum(sizes)
    Aa = np.zeros((na, na))
    Aa[:ni, :ni] = Ai
    Ca = np.zeros((3, na))
    j = ni
    for ci, ((n, c), size) in enumerate(zip(delays, sizes)):
        Aa[j, :ni] = Ci[zrows[ci]]
        for q in range(1, size):
            Aa[j + q, j + q - 1] = 1.0
        Ca[ci, j + n - 2 : j + n + 2] = c  # taps z(k-n+1) .. z(k-n-2) are s_{n-1} .. s_{n+2}
        j += size
    Ba = np.zeros((na, 1))
    Ba[:ni, 0] = Bi[:, 0]
    Ga = np.zeros((na, Bi.shape[1]))
    Ga[:ni, 0] = p.W * Bi[:, 0]
    Ga[:ni, 1:] = Bi[:, 1:]
    Rv = np.diag([p.V_e**2, p.V_psi**2, p.V_theta_a**2])
    Pk = scipy.linalg.solve_discrete_are(Aa.T, Ca.T, Ga @ Ga.T, Rv)
    L = Pk @ Ca.T @ np.linalg.inv(Ca @ Pk @ Ca.T + Rv)
    nr = int(round(p.tau_r / dt))
    c_theta = Ci[OUTPUTS.index("theta_a")]

    N = len(inputs["r"])
    x = np.zeros(Ap.shape[0])
    xprior = np.zeros(na)
    zhist = np.zeros((N, 3))
    ar_hist = np.zeros(N)
    rec = {name: np.zeros(N) for name in ("theta_sw", "e", "theta_a", "T_a", "alpha", "alpha_rd", "u", "gamma")}
    iu = INPUTS.index("u")
    ext = [(INPUTS.index(nm), inputs[nm]) for nm in ("r", "T_d", "F_y", "M_z") if nm in inputs]
    for k in range(N):
        yp = Cp @ x + sum(Dp[:, i] * h[k] for i, h in ext)
        zhist[k] = yp[zrows]
        zd = np.zeros(3)
        for ci, (n, c) in enumerate(delays):
            for i in range(4):
                kk = k - n + 1 - i
                if kk >= 0:
                    zd[ci] += c[i] * zhist[kk, ci]
        meas = zd + np.array([inputs["v_e"][k], inputs["v_psi"][k], inputs["v_theta_a"][k]])
        xhat = xprior + L @ (meas - Ca @ xprior)
        alpha = -(K @ xhat[:ni])[0]
        gamma = c_theta @ xhat[:ni]
        ar_hist[k] = p.k_r * (gamma - yp[OUTPUTS.index("theta_a")])
        alpha_rd = ar_hist[k - nr] if k - nr >= 0 else 0.0
        u = alpha + alpha_rd + inputs["w"][k]
        for name in ("theta_sw", "e", "theta_a", "T_a"):
            rec[name][k] = yp[OUTPUTS.index(name)]
        rec["alpha"][k], rec["alpha_rd"][k], rec["u"][k], rec["gamma"][k] = alpha, alpha_rd, u, gamma
        x = Ap @ x + Bp[:, iu] * u + sum(Bp[:, i] * h[k] for i, h in ext)
        xprior = Aa @ xhat + Ba[:, 0] * alpha
    return rec, K, L


@pytest.mark.parametrize(
    "n,changes",
    [
        (1, {}),
        (3, {}),
        (2, {"tau_r": 0.004, "k_r": 8.0}),
        (1, {"tau_r": 0.01, "tau_vi": 0.2, "tau_theta_a": 0.03}),
    ],
    ids=["t1", "t3", "t2-reflex-delay-rounds-to-0", "t1-one-sample-reflex-on-grid"],
)
def test_response_equals_independent_recursion(model, rel_err, n, changes):
    """DriverModel.response (all inputs, noises included) equals the driver's equations run
    sample by sample from the conventions of issue 2 section 5 (see _independent_recursion)."""
    p = sf.DriverParams().replace(**changes)
    tr = sf.trial(n, duration=20.0)
    m = model(p, tr)
    dist = tr.disturbance_signals(4)
    rng = np.random.default_rng(99)
    N = tr.n_samples
    inputs = {
        "r": dist["r"],
        "T_d": dist["T_d"],
        "w": p.W * rng.standard_normal(N),
        "v_e": p.V_e * rng.standard_normal(N),
        "v_psi": p.V_psi * rng.standard_normal(N),
        "v_theta_a": p.V_theta_a * rng.standard_normal(N),
    }
    # F_y, M_z (zero in the paper's trials) are plant inputs of the closed loop too: drive them
    # as unmodelled disturbances (the internal model has no filter for them in these trials)
    for nm, scale in (("F_y", 200.0), ("M_z", 300.0)):
        if nm in sf.CLOSED_LOOP_INPUTS:
            inputs[nm] = scale * np.convolve(rng.standard_normal(N), np.ones(50) / 50, mode="same")
    ref, K, L = _independent_recursion(p, tr, inputs)
    assert rel_err(m.lqr_gain, K) < 1e-8
    assert rel_err(m.kalman_gain, L) < 1e-6
    out = m.response(inputs, outputs=tuple(ref))
    for name, y in ref.items():
        if name == "alpha_rd" and p.k_r == 0.0:
            continue
        assert rel_err(out[name], y) < 1e-6, name


@pytest.mark.parametrize("n", [1, 3])
def test_noise_covariance_matches_monte_carlo(model, n):
    """Sample variances of theta_sw, theta_a, T_a from a 4,000 s noise-only run (400,000 samples,
    first 20 s discarded) match noise_covariance() within 5 %; the Bartlett standard error
    computed from the closed loop's own autocorrelation is below 5 %/3, so 5 % is >= 3 sigma."""
    p = sf.DriverParams()
    m = model(p, n)
    names = ("theta_sw", "theta_a", "T_a")
    cov = m.noise_covariance(outputs=names)
    N = 400_000
    rng = np.random.default_rng(1000 + n)
    z = rng.standard_normal((4, N))
    out = m.response(
        {"w": p.W * z[0], "v_e": p.V_e * z[1], "v_psi": p.V_psi * z[2], "v_theta_a": p.V_theta_a * z[3]}, outputs=names
    )
    skip = 2000
    # Bartlett: var(s^2)/sigma^4 = (2/N)(1 + 2 sum_k rho_k^2), rho_k = C A^k S C' / C S C'
    A, B, C, _ = m.matrices()
    cols = [sf.CLOSED_LOOP_INPUTS.index(c) for c in ("w", "v_e", "v_psi", "v_theta_a")]
    Bn = B[:, cols] * np.array([p.W, p.V_e, p.V_psi, p.V_theta_a])
    S = scipy.linalg.solve_discrete_lyapunov(A, Bn @ Bn.T)
    Cr = C[[OUT.index(nm) for nm in names]]
    X = S @ Cr.T
    c0 = np.einsum("ij,ji->i", Cr, X)
    np.testing.assert_allclose(c0, np.diag(cov.matrix), rtol=1e-8)
    acc = np.zeros(len(names))
    for _ in range(10_000):  # 100 s of lags; rho has decayed below 1e-6 by then
        X = A @ X
        acc += (np.einsum("ij,ji->i", Cr, X) / c0) ** 2
    se = np.sqrt(2.0 * (1.0 + 2.0 * acc) / (N - skip))
    assert np.all(se < 0.05 / 3)
    for i, nm in enumerate(names):
        v = np.var(out[nm][skip:])
        assert v == pytest.approx(cov.var(nm), rel=0.05), (nm, v / cov.var(nm) - 1, se[i])
        assert cov.std(nm) == pytest.approx(math.sqrt(cov.var(nm)))


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("delays", [{}, {"tau_vi": 0.45, "tau_theta_a": 0.14}])
@pytest.mark.parametrize("outputs", [("T_a", "e", "psi", "theta_a"), ("T_a", "e", "u", "gamma")])
def test_unit_noise_covariances_equal_one_source_at_a_time(n, delays, outputs):
    # the four sources at once (plant outputs: on the 81-state plant/error loop; with driver outputs: on the
    # whole loop) against each source's stationary_covariance by Smith doubling (residual below 1e-14):
    # measured at most 1.1e-10 relative on the diagonal; the plain bilinear route of stationary_covariance is
    # off by up to 1e-8 near the slow pole, so it is compared at that tolerance
    model = sf.DriverModel(sf.DriverParams(**delays), sf.trial(n))
    many = model.unit_noise_covariances(outputs=outputs)
    assert sorted(many) == sorted(("w", "v_e", "v_psi", "v_theta_a"))
    for name, cov in many.items():
        ref = model.stationary_covariance(outputs=outputs, component=name, per_unit_variance=True, method="doubling")
        one = model.stationary_covariance(outputs=outputs, component=name, per_unit_variance=True)
        assert cov.names == one.names and cov.per_unit_variance and cov.component == name
        np.testing.assert_allclose(np.diag(cov.matrix), np.diag(ref.matrix), rtol=5e-10, atol=0)
        np.testing.assert_allclose(np.diag(one.matrix), np.diag(ref.matrix), rtol=2e-8, atol=0)
        np.testing.assert_allclose(cov.matrix, ref.matrix, rtol=1e-8, atol=1e-12 * np.max(np.abs(ref.matrix)))
