"""A vehicle the linear model only approximates: saturating tyres, closed with the linear LQG driver.

The driver of :class:`steerfeel.DriverModel` keeps its linear internal
model (the paper's single-track vehicle with linear tyres, Niu & Cole [1]_
section 2); the vehicle it steers here has axle lateral forces from Pacejka's
Magic Formula [2]_ instead, with the same cornering stiffness at zero slip.
At small slip angles the two vehicles agree; the larger the lateral
acceleration, the more the tyres saturate and the more the driver's
internal model is wrong.  This makes records that the fitting model did not
make (docs/validation.md, "Data the fitting model did not make").

The vehicle runs in continuous time between samples: classical Runge-Kutta
(RK4) with ``substeps`` steps per sample, the inputs held over the sample
(as the zero-order hold of the linear plant).  The driver is the discrete
system of :meth:`steerfeel.DriverModel.driver_system`.  With linear tyres
and ``substeps=None`` the plant step is the exact ZOH map, and the
interconnection reproduces :meth:`steerfeel.DriverModel.response` to
rounding (tests/model/test_nonlinear.py).

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024.
.. [2] H. B. Pacejka, *Tire and Vehicle Dynamics*, 3rd ed.,
   Butterworth-Heinemann, 2012, section 4.3 (the Magic Formula,
   ``F = D sin(C arctan(B alpha))``, lateral shape factor C about 1.3).
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from steerfeel.driver import CLOSED_LOOP_INPUTS
from steerfeel.errors import ParameterError, UnstableClosedLoop
from steerfeel.plant import (
    INPUTS,
    OUTPUTS,
    PLANT_PARAMETERS,
    STATES,
    discrete_plant,
    plant_expressions,
    plant_parameter_vector,
)

__all__ = [
    "GRAVITY",
    "MAGIC_FORMULA_SHAPE",
    "magic_formula_lateral_force",
    "axle_loads",
    "nonlinear_response",
]

GRAVITY = 9.81
"""float: gravitational acceleration [m/s^2]."""

MAGIC_FORMULA_SHAPE = 1.3
"""float: the Magic Formula's shape factor C for lateral force [-] ([2]_ section 4.3)."""


def magic_formula_lateral_force(alpha, *, C_alpha, F_z, mu=1.0, shape=MAGIC_FORMULA_SHAPE, sin=np.sin, atan=np.arctan):
    """Lateral force of an axle by the Magic Formula with the given cornering stiffness [2]_.

    ``F = D sin(C arctan(B alpha))`` with peak ``D = mu F_z``, shape ``C``
    and stiffness factor ``B = C_alpha / (C D)``, so that the slope at zero
    slip is the cornering stiffness ``C_alpha`` of the linear model.

    Parameters
    ----------
    alpha : float or array_like
        Slip angle [rad].
    C_alpha : float
        Cornering stiffness at zero slip [N/rad].
    F_z : float
        Vertical load on the axle [N].
    mu : float, optional
        Friction coefficient [-] (default 1.0, dry asphalt).
    shape : float, optional
        Shape factor C [-] (default :data:`MAGIC_FORMULA_SHAPE`).
    sin, atan : callable, optional
        The functions to use (``casadi.sin``, ``casadi.atan`` for symbols).

    Returns
    -------
    float or ndarray
        Lateral force [N], at most ``mu F_z`` in magnitude.
    """
    D = mu * F_z
    B = C_alpha / (shape * D)
    return D * sin(shape * atan(B * alpha))


def axle_loads(*, m, a, b):
    """Static vertical loads on the front and rear axle, ``(m g b / L, m g a / L)`` [N].

    ``m`` [kg], ``a``, ``b`` [m] (distances of the front and rear axle from the centre of mass); numbers or
    CasADi symbols.
    """
    L = a + b
    return m * GRAVITY * b / L, m * GRAVITY * a / L


def _magic_axles(alpha_f, alpha_r, P, tyre):
    F_zf, F_zr = axle_loads(m=P["m"], a=P["a"], b=P["b"])
    kw = {"mu": tyre[0], "shape": tyre[1], "sin": ca.sin, "atan": ca.atan}
    return (
        magic_formula_lateral_force(alpha_f, C_alpha=P["C_f"], F_z=F_zf, **kw),
        magic_formula_lateral_force(alpha_r, C_alpha=P["C_r"], F_z=F_zr, **kw),
    )


@functools.cache
def _plant_functions(substeps: int, linear: bool):
    """CasADi Functions ``output(x, w, p, tyre) -> y`` and ``advance(x, w, p, tyre, dt) -> x_next`` (RK4, inputs held).

    ``tyre = [mu, shape]``; ``linear``: the paper's linear tyres (``tyre`` unused), for checks of the
    integration against the exact ZOH map.
    """
    p = ca.SX.sym("p", len(PLANT_PARAMETERS))
    x = ca.SX.sym("x", len(STATES))
    w = ca.SX.sym("w", len(INPUTS))
    tyre = ca.SX.sym("tyre", 2)
    dt = ca.SX.sym("dt")
    forces = None if linear else (lambda af, ar, P: _magic_axles(af, ar, P, tyre))
    rhs, y = plant_expressions(p, x, w, tyre_forces=forces)
    f = ca.Function("f", [x, w, p, tyre], [rhs])
    h = dt / substeps
    xk = x
    for _ in range(substeps):
        k1 = f(xk, w, p, tyre)
        k2 = f(xk + 0.5 * h * k1, w, p, tyre)
        k3 = f(xk + 0.5 * h * k2, w, p, tyre)
        k4 = f(xk + h * k3, w, p, tyre)
        xk = xk + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    output = ca.Function("plant_output", [x, w, p, tyre], [y], ["x", "w", "p", "tyre"], ["y"])
    advance = ca.Function("plant_advance", [x, w, p, tyre, dt], [xk], ["x", "w", "p", "tyre", "dt"], ["x_next"])
    return output, advance


def nonlinear_response(model, inputs, *, noise=None, mu=1.0, shape=MAGIC_FORMULA_SHAPE, substeps=4):
    """The driver of ``model`` steering a vehicle with Magic-Formula tyres, from rest.

    Parameters
    ----------
    model : steerfeel.DriverModel
        The driver (its parameters, trial and linear internal model).  The
        vehicle takes the same parameters, except that its axle forces
        saturate.
    inputs : dict of str to ndarray
        Histories of ``r`` [m], ``T_d`` [N m] and optionally ``F_y`` [N],
        ``M_z`` [N m], all of length N, at ``model.trial.dt``.
    noise : dict of str to ndarray, optional
        Histories of the driver noises ``w`` [N m], ``v_e`` [m], ``v_psi``
        [rad], ``v_theta_a`` [rad] (missing ones zero; default none).
    mu : float, optional
        Friction coefficient [-]; ``math.inf`` gives linear tyres.
    shape : float, optional
        Magic Formula shape factor C [-].
    substeps : int or None, optional
        RK4 steps per sample (default 4).  ``None`` with ``mu=math.inf``:
        the exact ZOH map of the linear plant (the interconnection then
        equals :meth:`~steerfeel.DriverModel.response`, to rounding).

    Returns
    -------
    dict of str to ndarray
        Every closed-loop output (:data:`steerfeel.CLOSED_LOOP_OUTPUTS`: the plant's and the driver's
        ``alpha``, ``alpha_rd``, ``u``, ``gamma``), length N.

    Raises
    ------
    ParameterError
        For unknown or mismatched inputs or bad options.
    UnstableClosedLoop
        If ``model``'s closed loop is not stable.
    """
    if not (isinstance(mu, (int, float)) and mu > 0):
        raise ParameterError(f"mu must be > 0 (math.inf for linear tyres), got {mu!r}")
    if substeps is None and math.isfinite(mu):
        raise ParameterError("substeps=None (the exact ZOH map) needs linear tyres, mu=math.inf")
    if substeps is not None and (isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1):
        raise ParameterError(f"substeps must be a whole number >= 1 or None, got {substeps!r}")
    known_in = tuple(model.input_names)  # the measured inputs: r, T_d, F_y, M_z
    known_noise = tuple(n for n in CLOSED_LOOP_INPUTS if n not in known_in)  # the driver's noises
    noise = {} if noise is None else dict(noise)
    bad = sorted(set(inputs) - set(known_in)) + sorted(set(noise) - set(known_noise))
    if bad:
        raise ParameterError(f"unknown input '{bad[0]}' (known: {', '.join(known_in + known_noise)})")
    if "r" not in inputs or "T_d" not in inputs:
        raise ParameterError("inputs need 'r' and 'T_d'")
    series = {k: np.asarray(v, float) for k, v in {**inputs, **noise}.items()}
    lengths = {len(v) for v in series.values()}
    if len(lengths) != 1:
        raise ParameterError("all input and noise histories must have the same length")
    (N,) = lengths
    if not model.is_stable:
        raise UnstableClosedLoop(f"trial {model.trial.number}: {model.reason}", model.spectral_radius)
    trial, params = model.trial, model.params
    drv = model.driver_system()
    Ad, Bd, Cd, Dd = (np.asarray(M, float) for M in (drv.A, drv.B, drv.C, drv.D))
    W = np.zeros((N, len(INPUTS)))
    for name in ("T_d", "F_y", "M_z", "r"):
        if name in series:
            W[:, INPUTS.index(name)] = series[name]
    # the driver's inputs: the sensed plant outputs, then the noises (DriverModel.driver_system)
    sensed = [n for n in drv.input_labels if n not in known_noise]
    V = np.column_stack([series.get(n, np.zeros(N)) for n in drv.input_labels if n in known_noise])
    iu = INPUTS.index("u")
    zrows = [OUTPUTS.index(c) for c in sensed]
    if substeps is None:
        Ap, Bp, Cp, Dp = discrete_plant(params, trial)

        def output(x, w):
            return Cp @ x + Dp @ w

        def advance(x, w):
            return Ap @ x + Bp @ w

    else:
        out_fn, adv_fn = _plant_functions(int(substeps), not math.isfinite(mu))
        pvec = plant_parameter_vector(params, trial.d)
        tyre = np.array([mu if math.isfinite(mu) else 1.0, shape], float)

        def output(x, w):
            return np.asarray(out_fn(x, w, pvec, tyre)).ravel()

        def advance(x, w):
            return np.asarray(adv_fn(x, w, pvec, tyre, trial.dt)).ravel()

    names = list(drv.output_labels)
    ku = names.index("u")
    Y = np.empty((N, len(OUTPUTS)))
    U = np.empty((N, len(names)))
    xd = np.zeros(Ad.shape[0])
    xp = np.zeros(len(STATES))
    for k in range(N):
        w = W[k].copy()
        y = output(xp, w)  # the plant's outputs do not depend on u at the same sample (no feed-through)
        ek = np.concatenate([y[zrows], V[k]])
        d = Cd @ xd + Dd @ ek
        w[iu] = d[ku]
        xp = advance(xp, w)
        xd = Ad @ xd + Bd @ ek
        Y[k] = y
        U[k] = d
    out = {name: Y[:, i] for i, name in enumerate(OUTPUTS)}
    out.update({name: U[:, i] for i, name in enumerate(names)})
    return out
