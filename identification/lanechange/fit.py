"""Identification of the lane-change driver models: direct and indirect, delay scan, 2-fold validation.

Papers 000 (section 4-5) and 001 (sections II-III).  A log (``time``,
``lane``, ``wind``, ``error`` = lane - y, ``theta_sw``) is a
:class:`steerfeel.io.LaneChangeRecord`; the plant is the known
:class:`steerfeel.lanechange.LaneChangePlant` at the log's sample period.

Methods
-------
``direct`` (open loop)
    The model is driven by the measured error (and, for Donges, the heading
    psi reconstructed through the known plant from the measured plant input);
    the criterion is 1 - ME of theta_sw.
``indirect`` (closed loop)
    The model drives the known plant, whose inputs are the measured desired
    lane and wind; the criterion is 1 - the mean of the MEs of the control
    error and theta_sw (000 section 4).  An unstable candidate is simply a
    bad fit (its simulated error grows); only a simulation that diverges
    numerically (``|theta_sw| > 1e12`` rad) gets the optimiser's finite penalty.
    Nothing else steers the search away from unstable loops.

Both scan the driver delay d_r over a range and keep the delay with the best
training criterion (000 section 4); a best delay at the end of the range is
flagged (``at_delay_bound``).  For each delay the coefficients are
found by the toolkit's one optimiser (:func:`identification.engine.optimize.refine_least_squares`,
bounded trust-region least squares on a :class:`identification.Problem`:
the criteria are sums of squared residuals), started from the
equation-error (ARX) least-squares estimate at that delay; the indirect fit
starts from the better (by its own criterion) of the direct output-error
optimum at that delay and a generic stable driver of the model's structure
(crossover near 1 rad/s).  The second start matters: where the wind
dominates, the direct estimate can have the wrong sign of the lateral gain
(the bias towards the inverse plant that 000 and 001 describe), and a local
refinement from it ends in an unstable basin.  The scan is
coarse to fine for the indirect method: every ``delay_step``-th delay with
a few least-squares iterations (enough to rank the delays: the indirect
criterion varies smoothly with the delay), then, with fully converged fits,
the best coarse delay and a walk to better neighbours within the coarse
step.  ``delay_step=1`` converges every delay (the papers' exhaustive scan).
The direct method always scans every delay: its fits are cheap, and its
output-error criterion has local minima, so each delay also starts from
the neighbouring delay's optimum.

Validation (000 section 5, 001 section III): the first two lane changes are
removed (``steerfeel.lanechange.trim_start``), the rest is split into two
folds; a model trained on one fold is validated on the other, in closed loop
(error and theta_sw) and in open loop (theta_sw: the only output an open-loop
model predicts), and the other way round; the ME of each output is averaged
over the two folds.  Segments never start from zero (see
:mod:`steerfeel.lanechange.simulation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from identification.engine.optimize import refine_least_squares
from identification.engine.problem import Problem
from identification.metrics import model_efficiency
from steerfeel.contract import build_driver_model
from steerfeel.errors import DataError, ParameterError, SteerfeelError
from steerfeel.files import to_jsonable
from steerfeel.io import LaneChangeRecord
from steerfeel.lanechange import LaneChangePlant, closed_loop, get_model, loop_stability, open_loop
from steerfeel.lanechange.forcing import trim_start

__all__ = [
    "LaneChangeConfig",
    "LaneChangeData",
    "LaneChangeFit",
    "CrossValidation",
    "METHODS",
    "prepare",
    "fit_lanechange",
    "evaluate",
    "cross_validate",
    "driver_model",
    "simulate_segment",
]

METHODS = ("direct", "indirect")
"""tuple of str: identification methods."""


class Diverged(SteerfeelError):
    """A closed-loop simulation diverged numerically (penalised by the optimiser)."""


@dataclass(frozen=True)
class LaneChangeConfig:
    """Settings of the lane-change identification.

    Attributes
    ----------
    delays : tuple of int
        Inclusive range ``(lo, hi)`` of driver delays d_r scanned [samples].
    delay_step : int
        Coarse step of the delay scan [samples] (1: exhaustive).
    n_removed : int
        Lane changes removed at the start of the record (000 section 5: 2).
    max_iter : int
        Least-squares iterations per delay of the fine scan (each about
        n + 1 simulations with the finite-difference Jacobian).
    coarse_iter : int
        Least-squares iterations per delay of the coarse scan (enough to rank
        the delays; the fine scan converges fully).
    """

    delays: tuple = (0, 100)
    delay_step: int = 5
    n_removed: int = 2
    max_iter: int = 50
    coarse_iter: int = 4

    def __post_init__(self):
        lo, hi = self.delays
        if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi):
            raise ParameterError(f"delays: expected 0 <= lo <= hi integers [samples], got {self.delays!r}")
        if not (isinstance(self.delay_step, int) and self.delay_step >= 1):
            raise ParameterError(f"delay_step: expected an integer >= 1, got {self.delay_step!r}")
        if not (isinstance(self.n_removed, int) and self.n_removed >= 0):
            raise ParameterError(f"n_removed: expected an integer >= 0, got {self.n_removed!r}")

    def replace(self, **changes):
        return replace(self, **changes)


@dataclass
class LaneChangeData:
    """A lane-change log prepared for fitting: arrays, plant, kept part and folds.

    Attributes
    ----------
    lane, wind, error, theta_sw : numpy.ndarray
        Measured signals (SI, rad).
    psi : numpy.ndarray
        Heading [rad] reconstructed through the known plant over the whole record.
    plant : LaneChangePlant
    Ts : float
        Sample period [s] (the mean time step, the papers' rule).
    jitter : float
        std/mean of the time steps [-].
    start : int
        First sample kept (after the removed lane changes).
    folds : list of (int, int)
        The two halves of the kept part, [start, stop) in samples.
    source : str
    """

    lane: np.ndarray
    wind: np.ndarray
    error: np.ndarray
    theta_sw: np.ndarray
    psi: np.ndarray
    plant: LaneChangePlant
    Ts: float
    jitter: float
    start: int
    folds: list
    source: str
    _recon: dict = field(default_factory=dict, repr=False)

    def reconstruction(self, k0):
        """Plant state at sample ``k0`` from the measured plant input (cached)."""
        if k0 not in self._recon:
            self._recon[k0] = self.plant.reconstruct(self.theta_sw + self.wind, self.lane - self.error, stop=k0)
        return self._recon[k0]


def prepare(record: LaneChangeRecord, *, n_removed=2, change_times=None) -> LaneChangeData:
    """Arrays, plant, the kept part and the two folds of a lane-change log.

    Parameters
    ----------
    record : LaneChangeRecord
        The log (read with :func:`steerfeel.io.read_lanechange_data`).
    n_removed : int
        Lane changes removed at the start (000 section 5).
    change_times : sequence of float, optional
        Instants the desired lane switches [s]; by default found from the
        ``lane`` column (every sample where it changes).
    """
    if not isinstance(record, LaneChangeRecord):
        raise DataError("lane-change fit: expected a LaneChangeRecord (read with read_lanechange_data)")
    src = record.metadata.get("file") or record.metadata.get("driver") or "<data>"
    t = record.time
    lane = np.asarray(record["lane"], float)
    if change_times is None:
        idx = np.flatnonzero(np.diff(lane) != 0.0) + 1
        change_times = t[idx] - t[0]
    try:
        t_keep = trim_start(list(change_times), n_removed=n_removed) if n_removed else 0.0
    except ParameterError:
        raise DataError(
            f"{src}: column 'lane': found {len(change_times)} lane change(s); "
            f"{n_removed + 1} or more are needed to remove the first {n_removed}"
        ) from None
    Ts = float(record.dt)
    start = int(np.searchsorted(t - t[0], t_keep - 1e-9 * Ts))
    n = t.size
    mid = start + (n - start) // 2
    plant = LaneChangePlant(Ts)
    if n - start < 4 * (plant.d_S + 1):
        raise DataError(f"{src}: record too short: {n - start} samples left after removing {n_removed} lane changes")
    theta = np.asarray(record["theta_sw"], float)
    wind = np.asarray(record["wind"], float)
    error = np.asarray(record["error"], float)
    recon = plant.reconstruct(theta + wind, lane - error, stop=n)
    jitter = float((record.metadata.get("sampling") or {}).get("jitter", np.std(np.diff(t)) / Ts if n > 2 else 0.0))
    return LaneChangeData(
        lane=lane,
        wind=wind,
        error=error,
        theta_sw=theta,
        psi=recon["psi"],
        plant=plant,
        Ts=Ts,
        jitter=jitter,
        start=start,
        folds=[(start, mid), (mid, n)],
        source=str(src),
    )


# ---------------------------------------------------------------------------
# criteria


def driver_model(model: str, params: dict, delay: int, Ts: float):
    """A lane-change driver model built through the driver-model registry.

    Every model the lane-change fit simulates is built here, by name, with
    :func:`steerfeel.contract.build_driver_model` (the builder registered
    under ``model``, called with ``(params plus "delay", Ts)``).

    Parameters
    ----------
    model : str
        Its registered name (``"mcruer"``, ``"mcruer1"``, ``"donges"``).
    params : dict of str to float
        Its discrete coefficients [their units].
    delay : int
        Its delay [samples].
    Ts : float
        Sample period [s].

    Returns
    -------
    steerfeel.lanechange.simulation.LaneChangeDriver
        The model (a :class:`steerfeel.contract.DriverModelProtocol`); the
        simulators use its ``polynomials``.
    """
    return build_driver_model(model, {**params, "delay": delay}, Ts)


def simulate_segment(model, params, delay, data, segment, loop, *, check_stability=True):
    """A model's response on one segment of a prepared record, open or closed loop.

    Parameters
    ----------
    model : str or steerfeel.lanechange.LaneChangeModel
        The driver model's registered name (or its structure,
        :func:`steerfeel.lanechange.get_model`); it is built with
        :func:`driver_model`.
    params : dict
        Its discrete coefficients [their units].
    delay : int
        Its delay [samples].
    data : LaneChangeData
        The prepared record (:func:`prepare`).
    segment : tuple of int
        ``(start, stop)`` sample indices.
    loop : {"open", "closed"}
        Open loop: the handwheel angle from the measured error; closed loop:
        error and handwheel angle with the plant.
    check_stability : bool
        Closed loop only: refuse an unstable loop.

    Returns
    -------
    dict of str to numpy.ndarray
        ``theta_sw`` [rad] (and, closed loop, ``error`` [m]) over the segment.
    """
    poly = driver_model(getattr(model, "name", model), params, delay, data.Ts).polynomials
    a, b = segment
    if loop == "open":
        return {"theta_sw": open_loop(poly, error=data.error, theta_sw=data.theta_sw, psi=data.psi, start=a, stop=b)}
    return closed_loop(
        poly,
        plant=data.plant,
        lane=data.lane,
        wind=data.wind,
        error=data.error,
        theta_sw=data.theta_sw,
        start=a,
        stop=b,
        reconstruction=data.reconstruction(a),
        check_stability=check_stability,
    )


class _Criterion:
    """1 - ME (direct) or 1 - mean ME (indirect) of one model, delay and training segment.

    The criterion is a sum of squares: ``residuals`` r gives it as sum(r^2),
    with r = (sim - measured) / sqrt(k SST) per output (k outputs).
    """

    def __init__(self, model_name, delay, data, segment, method):
        self.model_name, self.delay, self.data, self.segment, self.method = model_name, delay, data, segment, method
        a, b = segment
        self._sst_t = float(np.sum((data.theta_sw[a:b] - data.theta_sw[a:b].mean()) ** 2))
        self._sst_e = float(np.sum((data.error[a:b] - data.error[a:b].mean()) ** 2))

    def residuals(self, values):
        model = self.model_name
        a, b = self.segment
        with np.errstate(all="ignore"):  # an unstable candidate filter: non-finite -> rejected / penalised
            if self.method == "direct":
                sim = simulate_segment(model, values, self.delay, self.data, self.segment, "open")
                return (sim["theta_sw"] - self.data.theta_sw[a:b]) / math.sqrt(self._sst_t)
            sim = simulate_segment(model, values, self.delay, self.data, self.segment, "closed", check_stability=False)
            if sim["diverged"]:
                raise Diverged("closed loop diverged")
            return np.concatenate(
                [
                    (sim["error"] - self.data.error[a:b]) / math.sqrt(2.0 * self._sst_e),
                    (sim["theta_sw"] - self.data.theta_sw[a:b]) / math.sqrt(2.0 * self._sst_t),
                ]
            )

    def __call__(self, values):
        r = self.residuals(values)
        with np.errstate(all="ignore"):
            return float(np.dot(r, r))


def _bounds(model, Ts):
    """Search box of each coefficient; gains scale with the sample period (b ~ K Ts)."""
    scale = Ts / 0.007
    out = {}
    for name in model.param_names:
        lo, hi = model.bounds[name]
        if name in ("b1", "b_lat"):
            lo, hi = lo * scale, hi * scale
        out[name] = (lo, hi)
    return out


def _best_start(model, delay, data, segment, method, starts):
    """The start with the lowest criterion (one simulation each); returns ([start], evaluations)."""
    if len(starts) == 1:
        return starts, 0
    crit = _Criterion(model.name, delay, data, segment, method)
    bounds = _bounds(model, data.Ts)
    vals = []
    for st in starts:
        try:
            v = crit(_clip_into(st, bounds))
        except Diverged:
            v = math.inf
        vals.append(v if math.isfinite(v) else math.inf)
    return [starts[int(np.argmin(vals))]], len(starts)


def _clip_into(values, bounds):
    out = {}
    for n, v in values.items():
        lo, hi = bounds[n]
        w = hi - lo
        out[n] = float(np.clip(v if np.isfinite(v) else 0.5 * (lo + hi), lo + 1e-6 * w, hi - 1e-6 * w))
    return out


def _fit_delay(model, delay, data, segment, method, config, starts, max_iter=None):
    bounds = _bounds(model, data.Ts)
    names = model.param_names
    criterion = _Criterion(model.name, delay, data, segment, method)
    problem = Problem(names, [bounds[n][0] for n in names], [bounds[n][1] for n in names], objective=criterion)
    z0 = [problem.to_search(_clip_into(s, bounds)) for s in starts]
    results = refine_least_squares(
        problem, z0, residuals=criterion.residuals, max_iter=config.max_iter if max_iter is None else max_iter
    )
    best = min(results, key=lambda r: r.fun)
    return problem.from_search(best.x), float(best.fun), int(sum(r.n_evaluations for r in results))


@dataclass
class LaneChangeFit:
    """One identified lane-change driver model.

    Attributes
    ----------
    model : str
    method : str
    params : dict
        Discrete coefficients by name (b1, a1[, a2] for McRuer; a_lat, b_lat,
        K_psi for Donges); with ``delay_steps`` they feed straight back into
        ``driver_model(model, params, delay_steps, Ts)`` (:func:`driver_model`).
    delay_steps : int
        Driver delay d_r [samples].
    Ts : float
        Sample period [s].
    criterion : float
        Training criterion at the optimum [-].
    me_train : dict
        ME on the training segment: ``theta_sw`` (both methods), ``error``
        and ``mean`` (closed loop).
    scan : dict
        Criterion per delay scanned ``{delay: value}``.
    continuous : dict
        Continuous-time equivalent (``exists`` False with a ``reason`` where
        there is none).
    stable : bool
        Closed loop with the plant stable.
    spectral_radius : float
    segment : tuple of int
    n_evaluations : int
    at_delay_bound : bool
        The best delay is an end of the scanned range (widen it).
    """

    model: str
    method: str
    params: dict
    delay_steps: int
    Ts: float
    criterion: float
    me_train: dict
    scan: dict
    continuous: dict
    stable: bool
    spectral_radius: float
    segment: tuple
    n_evaluations: int
    at_delay_bound: bool = False

    def polynomials(self):
        """The identified model's difference equation (a :class:`steerfeel.lanechange.DriverPolynomials`)."""
        return driver_model(self.model, self.params, self.delay_steps, self.Ts).polynomials

    def to_dict(self):
        d = {
            k: getattr(self, k)
            for k in (
                "model",
                "method",
                "params",
                "delay_steps",
                "Ts",
                "criterion",
                "me_train",
                "continuous",
                "stable",
                "spectral_radius",
                "n_evaluations",
                "at_delay_bound",
            )
        }
        d["segment"] = list(self.segment)
        d["scan"] = {str(k): v for k, v in self.scan.items()}
        return to_jsonable(d, nonfinite="null")


def fit_lanechange(data: LaneChangeData, *, model, method, segment=None, config=None) -> LaneChangeFit:
    """Identify one driver model on one segment of a prepared log.

    Parameters
    ----------
    data : LaneChangeData
        From :func:`prepare`.
    model : {"mcruer", "mcruer1", "donges"}
    method : {"direct", "indirect"}
    segment : (int, int), optional
        Training samples [start, stop) (default: the whole kept part).
    config : LaneChangeConfig, optional

    Returns
    -------
    LaneChangeFit
    """
    m = get_model(model)
    if method not in METHODS:
        raise ParameterError(f"--method: unknown method {method!r} (known: {', '.join(METHODS)})")
    cfg = LaneChangeConfig() if config is None else config
    seg = (data.start, data.folds[-1][1]) if segment is None else tuple(int(v) for v in segment)
    lo, hi = cfg.delays

    scan, fits, n_eval = {}, {}, 0
    direct = {}

    def direct_at(d):
        """Direct (open-loop) fit at delay d, started from the ARX estimate and from the nearest
        delay already fitted (the output-error criterion has local minima)."""
        nonlocal n_eval
        if d not in direct:
            near = min(direct, key=lambda k: abs(k - d)) if direct else None
            arx = m.equation_error_start(
                theta_sw=data.theta_sw, error=data.error, psi=data.psi, delay=d, start=seg[0], stop=seg[1]
            )
            starts = [arx] + ([direct[near][0]] if near is not None else [])
            starts, ne = _best_start(m, d, data, seg, "direct", starts)
            n_eval += ne
            p, f, ne = _fit_delay(m, d, data, seg, "direct", cfg, starts)
            n_eval += ne
            direct[d] = (p, f)
        return direct[d]

    if method == "direct":
        for d in range(lo, hi + 1):  # cheap: every delay
            direct_at(d)
        scan = {d: f for d, (_, f) in direct.items()}
        fits = {d: p for d, (p, _) in direct.items()}
        best = min(scan, key=scan.get)
    else:

        def at(delay, max_iter, extra_starts=()):
            nonlocal n_eval
            if delay in fits and max_iter <= cfg.coarse_iter:
                return
            starts = [direct_at(delay)[0], m.from_continuous(m.prior, data.Ts)[0], *extra_starts]
            starts, ne = _best_start(m, delay, data, seg, "indirect", starts)
            n_eval += ne
            p, f, ne = _fit_delay(m, delay, data, seg, "indirect", cfg, starts, max_iter=max_iter)
            n_eval += ne
            fits[delay], scan[delay] = p, f

        # coarse: every delay_step-th delay, a few iterations (enough to rank the delays)
        for d in range(lo, hi + 1, cfg.delay_step):
            at(d, cfg.coarse_iter if cfg.delay_step > 1 else cfg.max_iter)
        best = min(scan, key=scan.get)
        if cfg.delay_step > 1:
            # fine: converge at the best coarse delay, then walk to better neighbours (within the
            # coarse step) with fully converged fits
            converged = set()

            def full(d):
                if d not in converged:
                    at(d, cfg.max_iter, extra_starts=(fits[best],) if best in fits else ())
                    converged.add(d)
                return scan[d]

            window = range(max(lo, best - cfg.delay_step + 1), min(hi, best + cfg.delay_step - 1) + 1)
            cur = best
            full(cur)
            while True:
                cand = [d for d in (cur - 1, cur + 1) if d in window]
                vals = {d: full(d) for d in cand}
                nxt = min(vals, key=vals.get) if vals else cur
                if vals and vals[nxt] < scan[cur]:
                    cur = nxt
                else:
                    break
            best = cur
    params = fits[best]
    me = evaluate(m.name, params, best, data, seg, loops=("open", "closed") if method == "direct" else ("closed",))
    train = {"theta_sw": me["open"]["theta_sw"] if method == "direct" else me["closed"]["theta_sw"]}
    if method == "indirect":
        train.update(error=me["closed"]["error"], mean=me["closed"]["mean"])
    identified = driver_model(m.name, params, best, data.Ts)
    stab = loop_stability(identified.polynomials, data.plant)
    return LaneChangeFit(
        model=m.name,
        method=method,
        params=params,
        delay_steps=int(best),
        Ts=data.Ts,
        criterion=scan[best],
        me_train=train,
        scan=dict(sorted(scan.items())),
        continuous=identified.structure.continuous(params, best, data.Ts),
        stable=stab.stable,
        spectral_radius=stab.spectral_radius,
        segment=seg,
        n_evaluations=n_eval,
        at_delay_bound=bool(best in (lo, hi) and lo != hi),
    )


def evaluate(model, params, delay, data: LaneChangeData, segment, *, loops=("closed", "open")) -> dict:
    """ME of a model on a segment, in closed and/or open loop.

    Returns
    -------
    dict
        ``{"closed": {"error", "theta_sw", "mean", "stable", "diverged"},
        "open": {"theta_sw", "mean"}}`` for the loops asked.  An unstable
        closed loop has ``stable`` False and its MEs replaced by None
        ("unstable", never a number); ``raw`` keeps the finite values
        computed before any divergence, for the record.
    """
    m = get_model(model)  # a lane-change model (one message for an unknown name)
    out = {}
    if "open" in loops:
        a, b = segment
        with np.errstate(all="ignore"):
            sim = simulate_segment(m.name, params, delay, data, segment, "open")
            me_t = model_efficiency(data.theta_sw[a:b], sim["theta_sw"])
        me_t = me_t if math.isfinite(me_t) else None  # the model's own filter diverged
        out["open"] = {"theta_sw": me_t, "mean": me_t}
    if "closed" in loops:
        sim = simulate_segment(m.name, params, delay, data, segment, "closed")
        unstable = (not sim["stable"]) or sim["diverged"]
        with np.errstate(over="ignore", invalid="ignore"):
            finite = np.isfinite(sim["error"]) & np.isfinite(sim["theta_sw"])
            a, b = segment
            raw = None
            if finite.sum() > 2:
                me_e = model_efficiency(data.error[a:b][finite], sim["error"][finite])
                me_t = model_efficiency(data.theta_sw[a:b][finite], sim["theta_sw"][finite])
                raw = {"error": me_e, "theta_sw": me_t}
        if unstable:
            out["closed"] = {
                "error": None,
                "theta_sw": None,
                "mean": None,
                "stable": False,
                "diverged": bool(sim["diverged"]),
                "raw": raw,
            }
        else:
            out["closed"] = {
                "error": raw["error"],
                "theta_sw": raw["theta_sw"],
                "mean": 0.5 * (raw["error"] + raw["theta_sw"]),
                "stable": True,
                "diverged": False,
            }
    return out


@dataclass
class CrossValidation:
    """2-fold cross-validation of one model and method on one log (000 section 5, 001 section III).

    Attributes
    ----------
    model, method : str
    fits : list of LaneChangeFit
        Fold k's model (trained on fold k).
    validation : list of dict
        :func:`evaluate` of fold k's model on the other fold.
    me : dict
        Mean over the two folds: ``closed`` {error, theta_sw, mean} (None
        when any fold's model is unstable in closed loop), ``open``
        {theta_sw}.
    n_unstable : int
        Fold models unstable in closed loop.
    """

    model: str
    method: str
    fits: list
    validation: list
    me: dict
    n_unstable: int

    def to_dict(self):
        return to_jsonable(
            {
                "model": self.model,
                "method": self.method,
                "fits": [f.to_dict() for f in self.fits],
                "validation": self.validation,
                "me": self.me,
                "n_unstable": self.n_unstable,
            },
            nonfinite="null",
        )


def cross_validate(data: LaneChangeData, *, model, method, config=None) -> CrossValidation:
    """Train on each fold, validate on the other, in closed and open loop."""
    fits, val = [], []
    for k, seg in enumerate(data.folds):
        fit = fit_lanechange(data, model=model, method=method, segment=seg, config=config)
        other = data.folds[1 - k]
        fits.append(fit)
        val.append(evaluate(model, fit.params, fit.delay_steps, data, other, loops=("closed", "open")))
    n_unstable = sum(not v["closed"]["stable"] for v in val)
    closed = {}
    for key in ("error", "theta_sw", "mean"):
        vals = [v["closed"][key] for v in val]
        closed[key] = None if any(x is None for x in vals) else float(np.mean(vals))
    ol = [v["open"]["theta_sw"] for v in val]
    me = {"closed": closed, "open": {"theta_sw": None if any(x is None for x in ol) else float(np.mean(ol))}}
    return CrossValidation(
        model=get_model(model).name, method=method, fits=fits, validation=val, me=me, n_unstable=n_unstable
    )
