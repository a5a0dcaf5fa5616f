"""Simulating a driver in a trial: noise-free and noise-driven records.

:func:`simulate` realises the trial's disturbances (seeded, identical for
every driver), draws the driver's process and measurement noises (seeded per
driver and trial) and returns a :class:`steerfeel.io.TrialData` record of the
closed-loop response.
"""

from __future__ import annotations

import zlib

import numpy as np

from steerfeel.design import DEFAULT_EXPERIMENT, EXPERIMENTS, check_params_apparatus
from steerfeel.design import experiment as get_experiment
from steerfeel.driver import DriverModel
from steerfeel.io import TrialData
from steerfeel.parameters import FIXED
from steerfeel.signals import SIGNAL_UNITS

__all__ = ["simulate", "driver_noise", "noise_seed_sequence"]

RECORDED = (
    "e",
    "e_ts",
    "y",
    "psi",
    "r_z",
    "a_y",
    "theta_sw",
    "theta_c",
    "theta_a",
    "T_a",
    "F_yf",
    "alpha",
    "alpha_rd",
    "u",
)
"""Closed-loop outputs written to a simulated record (besides time, r, T_d)."""


def noise_seed_sequence(seed: int, trial_number: int, driver: str) -> np.random.SeedSequence:
    """Seed sequence of a driver's noise in one trial (from the user seed)."""
    return np.random.SeedSequence([int(seed), 1, int(trial_number), zlib.crc32(str(driver).encode())])


def driver_noise(params, n_samples: int, rng: np.random.Generator) -> dict:
    """Process and measurement noise histories (per-sample stds from ``params``).

    Returns
    -------
    dict of str to ndarray
        ``w`` [N m], ``v_e`` [m], ``v_psi`` [rad], ``v_theta_a`` [rad].
    """
    z = rng.standard_normal((4, n_samples))
    return {
        "w": params.W * z[0],
        "v_e": params.V_e * z[1],
        "v_psi": params.V_psi * z[2],
        "v_theta_a": params.V_theta_a * z[3],
    }


def simulate(
    params,
    trial,
    *,
    seed: int,
    noise: bool = True,
    driver: str = "default",
    model: DriverModel | None = None,
    experiment=None,
) -> TrialData:
    """Simulate one driver in one trial.

    Parameters
    ----------
    params : DriverParams
        Driver parameters.
    trial : Trial or int
        The trial (sample period, duration, disturbances), or a trial number
        of ``experiment`` (default ``niu_cole_2024``).
    seed : int
        User seed.  The disturbance histories depend on ``seed`` only (the
        same for every driver, as in the experiment); the driver noises on
        ``seed``, the trial number and ``driver``.
    noise : bool
        Add the driver's process and measurement noise (default True);
        False gives the deterministic response.
    driver : str
        Driver id, written to the record and used to seed its noise.
    model : DriverModel, optional
        An already built closed loop for ``params`` and ``trial``.
    experiment : Experiment, str or os.PathLike, optional
        The experiment the record is simulated in: ``params``' fixed fields
        must be its apparatus and ``trial`` one of its trials (a shorter
        duration allowed); the record's header then carries it
        (:meth:`steerfeel.Experiment.header`), so a fit uses it without
        being told.

    Returns
    -------
    TrialData
        ``time`` [s], ``r`` [m], ``T_d`` [N m] (``F_y`` [N], ``M_z`` [N m]
        where excited) and the outputs of :data:`RECORDED`, with metadata
        (trial, driver, dt, seed, noise, units, windows, duration, trail
        ``d``, ``apparatus``: the fixed parameters [SI], ``disturbances``:
        input, filter and std of each, and ``experiment`` when given).

    Raises
    ------
    ParameterError
        A trial with ``std = "record"`` (fitting only), or parameters or a
        trial that disagree with ``experiment``.
    UnstableClosedLoop
        If the driver's closed loop is unstable in this trial.
    """
    exp = None if experiment is None else get_experiment(experiment)
    if isinstance(trial, (int, np.integer)) and not isinstance(trial, bool):
        trial = (exp or EXPERIMENTS[DEFAULT_EXPERIMENT]).trial(int(trial))
    trial.check_numeric_stds()
    if exp is not None:
        check_params_apparatus(params, exp, source="params")
        exp.check_trial(trial)
    model = DriverModel(params, trial) if model is None else model
    n = trial.n_samples
    dist = trial.disturbance_signals(seed, n_samples=n)
    inputs = {"r": dist["r"], "T_d": dist["T_d"]}
    for name in ("F_y", "M_z"):
        if trial.std(name) > 0:
            inputs[name] = dist[name]
    if noise:
        rng = np.random.default_rng(noise_seed_sequence(seed, trial.number, driver))
        inputs.update(driver_noise(params, n, rng))
    out = model.response(inputs, outputs=RECORDED)
    signals = {"r": dist["r"], "T_d": dist["T_d"]}
    signals.update({name: dist[name] for name in ("F_y", "M_z") if trial.std(name) > 0})
    signals.update({name: out[name] for name in RECORDED})
    metadata = {
        "trial": trial.number,
        "driver": str(driver),
        "dt": trial.dt,
        "seed": int(seed),
        "noise": bool(noise),
        "duration": trial.duration,
        "windows": {k: list(v) for k, v in trial.windows.items()},
        "d": trial.d,
        "units": {name: SIGNAL_UNITS[name] for name in ("time", *signals)},
        "source": "steerfeel.simulate",
        "apparatus": {n: getattr(params, n) for n in FIXED},
        "disturbances": [
            {"input": d.input, "num": list(d.num), "den": list(d.den), "std": d.std} for d in trial.disturbances
        ],
    }
    if exp is not None:
        metadata["experiment"] = exp.header()
    return TrialData.from_arrays(trial.time(), metadata=metadata, **signals)
