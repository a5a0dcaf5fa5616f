"""The physical plant: muscle activation, Hill muscle, steering system, vehicle.

The physics is written as pure functions of physical quantities
(:func:`activation_derivatives`, :func:`hill_muscle_velocity`,
:func:`handwheel_acceleration`, :func:`column_acceleration`,
:func:`single_track_derivatives`).  They accept numbers or CasADi symbols, so
the linear plant of Niu & Cole [1]_ (figures 3 and 4) is assembled once,
symbolically, by :func:`_build_symbolic_plant` and exported as named numeric
CasADi Functions of the parameter vector (``A``, ``B``, ``C``, ``D`` and their
Jacobians).  :func:`plant` returns the continuous plant as a
``control.StateSpace`` with named signals; :func:`internal_model` returns the
driver's discrete internal model (ZOH plant in series with the ZOH
disturbance filters the trial excites).

All quantities are SI with angles in rad; small angles and linear tyres.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

from __future__ import annotations

import functools

import casadi as ca
import control
import numpy as np
import scipy.linalg

__all__ = [
    "STATES",
    "INPUTS",
    "OUTPUTS",
    "PLANT_PARAMETERS",
    "activation_derivatives",
    "hill_muscle_velocity",
    "handwheel_acceleration",
    "column_acceleration",
    "single_track_derivatives",
    "symbolic_plant",
    "plant_expressions",
    "plant_parameter_vector",
    "plant_matrices",
    "plant",
    "discrete_plant",
    "internal_model",
]

STATES = ("x_a1", "T_a", "theta_a", "theta_sw", "dtheta_sw", "theta_c", "dtheta_c", "v", "r_z", "psi", "y")
"""tuple of str: plant state names (units in ``steerfeel.signals``)."""

INPUTS = ("u", "T_d", "F_y", "M_z", "r", "T_m", "T_f")
"""tuple of str: plant input names."""

OUTPUTS = ("e", "e_ts", "y", "psi", "r_z", "a_y", "theta_sw", "theta_c", "theta_a", "T_a", "F_yf")
"""tuple of str: plant output names."""

PLANT_PARAMETERS = (
    "c_a",
    "I_arm",
    "tau_a1",
    "tau_a2",
    "k_a",
    "I_sw",
    "I_c",
    "k_t",
    "c_t",
    "k_sw",
    "c_sw",
    "G",
    "m",
    "I_z",
    "a",
    "b",
    "C_f",
    "C_r",
    "U",
    "t_s",
    "d",
)
"""tuple of str: the parameters the plant matrices depend on (``d`` from the trial)."""


# ----------------------------------------------------------------------------
# physics as pure functions (numbers or CasADi expressions)
# ----------------------------------------------------------------------------
def activation_derivatives(u, x_a1, T_a, *, tau_a1, tau_a2):
    """Two first-order activation lags u -> x_a1 -> T_a (Ha in [1]_).

    Parameters
    ----------
    u : float
        Muscle command [N m].
    x_a1, T_a : float
        First lag state and activation torque [N m].
    tau_a1, tau_a2 : float
        Lag time constants [s].

    Returns
    -------
    tuple
        (dx_a1/dt, dT_a/dt) [N m/s].
    """
    return (u - x_a1) / tau_a1, (x_a1 - T_a) / tau_a2


def hill_muscle_velocity(T_a, theta_a, theta_sw, *, c_a, k_a):
    """Muscle-length rate of the simplified Hill muscle (massless node).

    The tendon torque ``T_t = k_a (theta_a - theta_sw)`` equals the
    contractile element's ``T_a - c_a dtheta_a/dt`` (figure 4 of [1]_).

    Parameters
    ----------
    T_a : float
        Activation torque [N m].
    theta_a, theta_sw : float
        Muscle length and handwheel angle [rad].
    c_a : float
        Muscle damping [N m s/rad].
    k_a : float
        Tendon stiffness [N m/rad].

    Returns
    -------
    tuple
        (dtheta_a/dt [rad/s], tendon torque T_t [N m]).
    """
    T_t = k_a * (theta_a - theta_sw)
    return (T_a - T_t) / c_a, T_t


def handwheel_acceleration(T_t, theta_sw, dtheta_sw, theta_c, dtheta_c, *, I_sw, I_arm, k_t, c_t):
    """Angular acceleration of handwheel and arms [rad/s^2].

    ``(I_sw + I_arm) theta_sw'' = T_t - k_t (theta_sw - theta_c) - c_t (theta_sw' - theta_c')``.
    """
    return (T_t - k_t * (theta_sw - theta_c) - c_t * (dtheta_sw - dtheta_c)) / (I_sw + I_arm)


def column_acceleration(
    theta_sw, dtheta_sw, theta_c, dtheta_c, F_yf, *, T_d, T_m, T_f, I_c, k_t, c_t, k_sw, c_sw, d, G
):
    """Angular acceleration of the steering column [rad/s^2].

    ``I_c theta_c'' = k_t (theta_sw - theta_c) + c_t (theta_sw' - theta_c')
    - k_sw theta_c - c_sw theta_c' - (d/G) F_yf + T_d + T_m + T_f``; the
    aligning torque of the front lateral force acts through the trail ``d`` [m].
    """
    torque = (
        k_t * (theta_sw - theta_c)
        + c_t * (dtheta_sw - dtheta_c)
        - k_sw * theta_c
        - c_sw * dtheta_c
        - (d / G) * F_yf
        + T_d
        + T_m
        + T_f
    )
    return torque / I_c


def single_track_derivatives(delta, v, r_z, psi, *, F_y, M_z, m, I_z, a, b, C_f, C_r, U, tyre_forces=None):
    """Single-track (bicycle) vehicle at constant forward speed, linear tyres unless told otherwise.

    Parameters
    ----------
    delta : float
        Front-wheel steer angle [rad].
    v : float
        Lateral velocity [m/s].
    r_z : float
        Yaw rate [rad/s].
    psi : float
        Heading angle [rad].
    F_y, M_z : float
        Lateral-force [N] and yaw-moment [N m] disturbances.
    m, I_z, a, b, C_f, C_r, U : float
        Mass [kg], yaw inertia [kg m^2], axle distances [m], axle cornering
        stiffnesses [N/rad], forward speed [m/s].
    tyre_forces : callable, optional
        ``tyre_forces(alpha_f, alpha_r) -> (F_yf, F_yr)`` [N] from the axle
        slip angles [rad]; default the linear ``C_f alpha_f, C_r alpha_r``
        (:mod:`steerfeel.nonlinear` passes a saturating one).

    Returns
    -------
    dict
        ``dv``, ``dr_z``, ``dpsi``, ``dy`` (time derivatives), ``F_yf``,
        ``F_yr`` [N] and lateral acceleration ``a_y`` [m/s^2].
    """
    alpha_f = delta - (v + a * r_z) / U
    alpha_r = -(v - b * r_z) / U
    if tyre_forces is None:
        F_yf = C_f * alpha_f
        F_yr = C_r * alpha_r
    else:
        F_yf, F_yr = tyre_forces(alpha_f, alpha_r)
    a_y = (F_yf + F_yr + F_y) / m
    return {
        "dv": a_y - U * r_z,
        "dr_z": (a * F_yf - b * F_yr + M_z) / I_z,
        "dpsi": r_z,
        "dy": v + U * psi,
        "F_yf": F_yf,
        "F_yr": F_yr,
        "a_y": a_y,
    }


# ----------------------------------------------------------------------------
# the symbolic plant, built once
# ----------------------------------------------------------------------------
@functools.cache
def symbolic_plant():
    """Build the linear plant symbolically, once, and lock it.

    Returns
    -------
    dict of str to casadi.Function
        ``"ABCD"`` maps the parameter vector (order :data:`PLANT_PARAMETERS`)
        to ``(A, B, C, D)``; ``"A_jac"``, ``"B_jac"``, ``"C_jac"``, ``"D_jac"``
        map it to the Jacobian of the column-major vectorised matrix with
        respect to the parameters (shape ``(rows*cols, n_params)``).
    """
    p = ca.SX.sym("p", len(PLANT_PARAMETERS))
    x = ca.SX.sym("x", len(STATES))
    w = ca.SX.sym("w", len(INPUTS))
    rhs, yvec = plant_expressions(p, x, w)
    A = ca.jacobian(rhs, x)
    B = ca.jacobian(rhs, w)
    C = ca.jacobian(yvec, x)
    D = ca.jacobian(yvec, w)
    # the plant is linear: the Jacobians must not depend on x or w
    for M in (A, B, C, D):
        assert not ca.depends_on(M, ca.vertcat(x, w))
    pnames = list(PLANT_PARAMETERS)
    funcs = {"ABCD": ca.Function("plant_ABCD", [p], [A, B, C, D], ["p"], ["A", "B", "C", "D"])}
    for name, M in zip("ABCD", (A, B, C, D)):
        funcs[f"{name}_jac"] = ca.Function(
            f"plant_{name}_jac", [p], [ca.jacobian(ca.vec(M), p)], ["p"], [f"d{name}_dp"]
        )
    funcs["parameter_names"] = tuple(pnames)
    return funcs


def plant_expressions(p, x, w, *, tyre_forces=None):
    """The plant's right-hand side and outputs as CasADi expressions.

    Parameters
    ----------
    p, x, w : casadi.SX
        Parameter vector (order :data:`PLANT_PARAMETERS`), state (order
        :data:`STATES`) and input (order :data:`INPUTS`).
    tyre_forces : callable, optional
        Passed to :func:`single_track_derivatives` (default: linear tyres,
        the plant of the paper).

    Returns
    -------
    rhs, y : casadi.SX
        ``dx/dt`` (order :data:`STATES`) and the outputs (order :data:`OUTPUTS`).
    """
    P = {name: p[i] for i, name in enumerate(PLANT_PARAMETERS)}
    X = {name: x[i] for i, name in enumerate(STATES)}
    I = {name: w[i] for i, name in enumerate(INPUTS)}
    if tyre_forces is not None:
        axle = tyre_forces

        def tyre_forces(alpha_f, alpha_r):
            return axle(alpha_f, alpha_r, P)

    dx_a1, dT_a = activation_derivatives(I["u"], X["x_a1"], X["T_a"], tau_a1=P["tau_a1"], tau_a2=P["tau_a2"])
    dtheta_a, T_t = hill_muscle_velocity(X["T_a"], X["theta_a"], X["theta_sw"], c_a=P["c_a"], k_a=P["k_a"])

    def given(*names):
        """The plant parameters ``names`` as keyword arguments."""
        return {name: P[name] for name in names}

    veh = single_track_derivatives(
        X["theta_c"] / P["G"],
        X["v"],
        X["r_z"],
        X["psi"],
        F_y=I["F_y"],
        M_z=I["M_z"],
        tyre_forces=tyre_forces,
        **given("m", "I_z", "a", "b", "C_f", "C_r", "U"),
    )
    column = (X["theta_sw"], X["dtheta_sw"], X["theta_c"], X["dtheta_c"])
    ddtheta_sw = handwheel_acceleration(T_t, *column, **given("I_sw", "I_arm", "k_t", "c_t"))
    ddtheta_c = column_acceleration(
        *column,
        veh["F_yf"],
        T_d=I["T_d"],
        T_m=I["T_m"],
        T_f=I["T_f"],
        **given("I_c", "k_t", "c_t", "k_sw", "c_sw", "d", "G"),
    )
    rhs = ca.vertcat(
        dx_a1,
        dT_a,
        dtheta_a,
        X["dtheta_sw"],
        ddtheta_sw,
        X["dtheta_c"],
        ddtheta_c,
        veh["dv"],
        veh["dr_z"],
        veh["dpsi"],
        veh["dy"],
    )
    e = X["y"] - I["r"]
    out = {
        "e": e,
        "e_ts": e + P["U"] * P["t_s"] * X["psi"],
        "y": X["y"],
        "psi": X["psi"],
        "r_z": X["r_z"],
        "a_y": veh["a_y"],
        "theta_sw": X["theta_sw"],
        "theta_c": X["theta_c"],
        "theta_a": X["theta_a"],
        "T_a": X["T_a"],
        "F_yf": veh["F_yf"],
    }
    yvec = ca.vertcat(*[out[name] for name in OUTPUTS])
    return rhs, yvec


def plant_parameter_vector(params, d):
    """The plant's parameter vector in the order of :data:`PLANT_PARAMETERS` (the symbolic plant's ``p``).

    Parameters
    ----------
    params : DriverParams
        Model parameters.
    d : float
        The trail [m] (a property of the trial).

    Returns
    -------
    ndarray
    """
    vals = dict(params.as_dict())
    vals["d"] = float(d)
    return np.array([vals[n] for n in PLANT_PARAMETERS])


def plant_matrices(params, trial):
    """Continuous plant matrices (A, B, C, D) as numpy arrays.

    Parameters
    ----------
    params : DriverParams
        Model parameters.
    trial : Trial
        Supplies the trail ``d`` [m].

    Returns
    -------
    tuple of ndarray
        ``A`` (11x11), ``B`` (11x7), ``C`` (11x11), ``D`` (11x7) in the order
        of :data:`STATES`, :data:`INPUTS`, :data:`OUTPUTS`.
    """
    A, B, C, D = symbolic_plant()["ABCD"](plant_parameter_vector(params, trial.d))
    return np.array(A), np.array(B), np.array(C), np.array(D)


def plant(params, trial):
    """The continuous physical plant as a named ``control.StateSpace``.

    Inputs ``u``, ``T_d``, ``F_y``, ``M_z``, ``r``, ``T_m``, ``T_f``;
    outputs ``e``, ``e_ts``, ``y``, ``psi``, ``r_z``, ``a_y``, ``theta_sw``,
    ``theta_c``, ``theta_a``, ``T_a``, ``F_yf``; states :data:`STATES`.
    """
    A, B, C, D = plant_matrices(params, trial)
    return control.ss(A, B, C, D, inputs=list(INPUTS), outputs=list(OUTPUTS), states=list(STATES), name="plant")


def zoh(A, B, dt):
    """Exact zero-order-hold discretisation (Ad, Bd) of x' = A x + B u."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def discrete_plant(params, trial):
    """ZOH-discretised physical plant at ``trial.dt``: (Ad, Bd, C, D) arrays."""
    A, B, C, D = plant_matrices(params, trial)
    Ad, Bd = zoh(A, B, trial.dt)
    return Ad, Bd, C, D


def internal_model_matrices(params, trial, *, plant_discrete=None):
    """Matrices of the driver's discrete internal model (see :func:`internal_model`).

    ``plant_discrete`` may pass the already computed :func:`discrete_plant`.

    Returns
    -------
    dict
        ``A``, ``B_u`` (column), ``B_w`` (one column per excited disturbance,
        unit-variance white noise per sample), ``C``, ``noise_inputs``
        (names ``w_T``, ``w_r``, ...), ``states`` (names).
    """
    Ad, Bd, C, D = discrete_plant(params, trial) if plant_discrete is None else plant_discrete
    n = Ad.shape[0]
    filt = trial.discrete_filters()
    nf = sum(f["A"].shape[0] for f in filt)
    A = np.zeros((n + nf, n + nf))
    A[:n, :n] = Ad
    Bw = np.zeros((n + nf, len(filt)))
    Cm = np.zeros((C.shape[0], n + nf))
    Cm[:, :n] = C
    states = list(STATES)
    names = []
    j = n
    for i, f in enumerate(filt):
        k = f["A"].shape[0]
        col = INPUTS.index(f["input"])
        A[j : j + k, j : j + k] = f["A"]
        Bw[j : j + k, i] = f["B"][:, 0] * f["std"]
        # the filter output d(k) = Cf xf(k) is held over the sample: ZOH plant input
        # (the plant's B column of r is zero: r enters the outputs e, e_ts only)
        A[:n, j : j + k] += np.outer(Bd[:, col], f["C"][0])
        Cm[:, j : j + k] += np.outer(D[:, col], f["C"][0])
        states += [f"{f['name']}_{q + 1}" for q in range(k)]
        names.append(f["name"])
        j += k
    Bu = np.zeros((n + nf, 1))
    Bu[:n, 0] = Bd[:, INPUTS.index("u")]
    return {"A": A, "B_u": Bu, "B_w": Bw, "C": Cm, "noise_inputs": tuple(names), "states": tuple(states)}


def internal_model(params, trial):
    """The driver's internal model as a discrete ``control.StateSpace`` at ``trial.dt``.

    The ZOH-discretised plant in series with the ZOH-discretised disturbance
    filters of the disturbances the trial excites (each filter's output held
    over the sample, exactly as :meth:`Trial.disturbances` produces them).
    Inputs: ``u`` [N m] and one unit-variance white noise per excited
    disturbance (``w_T`` for ``T_d``, ``w_r`` for ``r``; ``w_F``, ``w_M`` when
    a trial uses ``F_y``, ``M_z``), the trial's per-sample stds folded into
    ``B``.  Outputs as :func:`plant`.
    """
    im = internal_model_matrices(params, trial)
    B = np.hstack([im["B_u"], im["B_w"]])
    D = np.zeros((im["C"].shape[0], B.shape[1]))
    return control.ss(
        im["A"],
        B,
        im["C"],
        D,
        trial.dt,
        inputs=["u", *im["noise_inputs"]],
        outputs=list(OUTPUTS),
        states=list(im["states"]),
        name="internal_model",
    )
