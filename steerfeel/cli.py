"""The ``steerfeel`` command line: a thin layer over the Python API.

Commands: ``simulate``, ``cohort``, ``plot``, ``params``, ``fit``, ``table``, ``report``,
``sensitivity``, ``sweep``, ``lanechange``, ``experiment``, ``demo`` (run
``steerfeel COMMAND --help`` for options and examples).  Results go to
stdout, progress and diagnostics to stderr.  Every user error (a
:class:`~steerfeel.errors.SteerfeelError`, or misuse of the options) is
reported as one line ``steerfeel: error: <message>`` on stderr with exit
status 2, no traceback and no partial output file.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from pathlib import Path

from steerfeel import __version__
from steerfeel.errors import ParameterError, SteerfeelError
from steerfeel.io import LOCK_NAME, check_lock, check_output_file, output_lock, remove_temporary_files
from steerfeel.threads import blas_limits

__all__ = ["main", "build_parser"]

EXIT_OK = 0
EXIT_USAGE = 2

DEMO_DRIVERS = 3
DEMO_TRIALS = (1, 2, 3)
DEMO_SEED = 2024
DEMO_DIR = "steerfeel-demo"
_DEMO_MARKER = "demo.json"

# Group means measured by Niu & Cole (2024), section 3.4: trial 2 -> trial 3 (13 drivers)
_PAPER_RMS = {"e": (0.401, 0.370), "theta_sw": (0.457, 0.410)}


class _UsageError(Exception):
    """Raised by the parser instead of printing usage and exiting."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (``steerfeel: error: ...``)."""

    def error(self, message):
        raise _UsageError(f"{message} (see '{self.prog} --help')")


class _Formatter(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog):
        super().__init__(prog, max_help_position=32)


# ----------------------------------------------------------------------------
# output helpers
# ----------------------------------------------------------------------------


class _Progress:
    """A progress line on stderr, rewritten in place; silent unless stderr is a TTY."""

    def __init__(self, stream=None, *, enabled=None):
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self._width = 0

    def __call__(self, step, total, text):
        if not self.enabled:
            return
        line = f"[{step}/{total}] {text}"
        pad = max(self._width - len(line), 0)
        self._width = len(line)
        self.stream.write("\r" + line + " " * pad)
        self.stream.flush()

    def done(self):
        if self.enabled and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self.stream.flush()
            self._width = 0


def _out(text=""):
    print(text, file=sys.stdout)


# ----------------------------------------------------------------------------
# option parsing helpers
# ----------------------------------------------------------------------------


def _int_type(minimum, what, maximum=None):
    """argparse type: an integer >= ``minimum`` (and <= ``maximum``)."""

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"at most {maximum}, got {text!r}")
        return value

    return parse


MAX_DRIVERS = 1000
"""int: most drivers a cohort or the demo draws (--drivers)."""
MAX_SWEEP_VALUES = 10_000
"""int: most values a sweep takes (--range N, --values)."""
MAX_SEEDS = 1000
"""int: most seeds a sweep averages (--seeds)."""
MAX_WORKERS = 256
"""int: most local worker processes (--workers)."""
MAX_SENSITIVITY_N = 2**20
"""int: most Sobol' base samples or Morris trajectories (--n)."""

_seed_type = _int_type(0, "non-negative", 2**63 - 1)
_count_type = _int_type(1, "positive")
_drivers_type = _int_type(1, "positive", MAX_DRIVERS)
_seeds_type = _int_type(1, "positive", MAX_SEEDS)
_workers_type = _int_type(1, "positive", MAX_WORKERS)


def _experiment_from_args(args):
    """The experiment of ``--experiment`` (default ``niu_cole_2024``)."""
    from steerfeel.design import DEFAULT_EXPERIMENT, experiment

    name = getattr(args, "experiment", None) or DEFAULT_EXPERIMENT
    try:
        return experiment(name)
    except ParameterError as exc:
        text = str(exc)
        raise ParameterError(text if text.startswith("--experiment") else f"--experiment: {text}") from None


def _get_trial(n, exp):
    try:
        return exp.trial(n)
    except ParameterError as exc:
        raise ParameterError(f"--trial: {exc}") from None


def _numeric_trials(numbers, exp):
    """Trials of the experiment for a forward study: their stds must be numbers, not "record"."""
    trials = [_get_trial(n, exp) for n in numbers]
    for t in trials:
        try:
            t.check_numeric_stds()
        except ParameterError as exc:
            raise ParameterError(f"--trial: {exc}") from None
    return trials


def _params_from_args(args, exp=None):
    """DriverParams from --params / --set and --set-param.

    With an explicit experiment (``exp``): the identified values come from the
    file, the named set or the defaults, the fixed ones are the
    experiment's, and a file or --set-param that states a different fixed
    value is refused.  Without one: the parameters as given (a file's fixed
    values kept), as before experiments existed.
    """
    from steerfeel.design import check_params_apparatus
    from steerfeel.parameters import PARAMETER_SETS, DriverParams, load_params

    base = DriverParams() if exp is None else exp.params()
    source = "parameters"
    if getattr(args, "params", None):
        params = load_params(args.params, base=base)
        source = str(args.params)
    elif getattr(args, "set", None):
        if args.set not in PARAMETER_SETS:
            raise ParameterError(f"--set: unknown parameter set {args.set!r} (known: {', '.join(PARAMETER_SETS)})")
        params = base.replace(**PARAMETER_SETS[args.set].identified())
    else:
        params = base
    if exp is not None:
        check_params_apparatus(params, exp, source=source)
    changes = {}
    for item in getattr(args, "set_param", None) or ():
        name, sep, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name:
            raise ParameterError(f"--set-param: expected NAME=VALUE, got {item!r}")
        try:
            number = float(value)
        except ValueError:
            raise ParameterError(f"--set-param {item}: value {value!r} is not a number") from None
        changes[name] = number
    if changes:
        try:
            params = params.replace(**changes)
        except ParameterError as exc:
            raise ParameterError(f"--set-param: {exc}") from None
        if exp is not None:
            check_params_apparatus(params, exp, source="--set-param")
    return params


def _scheduler_options(p):
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="Dask distributed scheduler, tcp://host:port or tls://host:port, instead of local workers. "
                        "A client runs what its scheduler sends back: use only a scheduler you trust, over TLS on a "
                        "shared network (docs/reliability.md)")
    p.add_argument("--tls-ca-file", metavar="PEM", help="with a tls:// scheduler: the CA that signed its certificate")
    p.add_argument("--tls-cert", metavar="PEM", help="with a tls:// scheduler: this client's certificate")
    p.add_argument("--tls-key", metavar="PEM", help="with a tls:// scheduler: this client's private key")


def _security(args):
    """TLS settings from --tls-ca-file/--tls-cert/--tls-key (None without them)."""
    files = (getattr(args, "tls_ca_file", None), getattr(args, "tls_cert", None), getattr(args, "tls_key", None))
    if not any(files):
        return None
    if not getattr(args, "scheduler", None):
        raise ParameterError("--tls-ca-file/--tls-cert/--tls-key: only with --scheduler tls://...")
    from identification.engine.parallel import tls_security

    return tls_security(ca_file=files[0], cert=files[1], key=files[2])


def _explicit_experiment(args):
    """The experiment of --experiment when it is given, else None."""
    return _experiment_from_args(args) if getattr(args, "experiment", None) else None


def _parse_window(text):
    """``None``, a window name, or ``(start, end)`` from ``START:END``."""
    if text is None:
        return None
    if ":" not in text:
        if not text.strip():
            raise ParameterError("--window: empty window name")
        return text.strip()
    start, _, end = text.partition(":")
    try:
        lo, hi = float(start), float(end)
    except ValueError:
        raise ParameterError(f"--window: expected identification, validation or START:END in s, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"--window: need START < END, got {text!r}")
    return (lo, hi)


def _check_extension(path, allowed, option="--out"):
    ext = os.path.splitext(str(path))[1].lower()
    if ext not in allowed:
        raise ParameterError(f"{option} {path}: unknown file type {ext or '(no extension)'!r} "
                             f"(expected {', '.join(allowed)})")


def _rms_after_discard(data, names):
    import numpy as np

    windows = data.metadata.get("windows") or {}
    start = windows["discard"][1] if "discard" in windows else data.time[0]
    mask = data.time >= start - 1e-9
    return {n: float(np.sqrt(np.mean(data[n][mask] ** 2))) for n in names if n in data}, float(start)


# ----------------------------------------------------------------------------
# commands
# ----------------------------------------------------------------------------


def _cmd_simulate(args):
    from steerfeel.io import write_trial_data
    from steerfeel.simulation import simulate

    from steerfeel.design import DEFAULT_EXPERIMENT, EXPERIMENTS, check_params_apparatus

    from steerfeel.manifest import check_driver_id

    _check_extension(args.out, (".csv", ".mat"))
    check_output_file(args.out, overwrite=args.overwrite, inputs=[args.params] if args.params else ())
    try:
        check_driver_id(args.driver, "--driver")
    except SteerfeelError as exc:
        raise ParameterError(str(exc)) from None
    explicit = _explicit_experiment(args)
    exp = explicit or EXPERIMENTS[DEFAULT_EXPERIMENT]
    t = _get_trial(args.trial, exp)
    params = _params_from_args(args, explicit)
    note = ""
    if explicit is None:
        try:
            check_params_apparatus(params, exp)
        except ParameterError:  # another car without an experiment: the record states its apparatus
            exp = None
            note = (f"note: the parameters' apparatus is not that of {DEFAULT_EXPERIMENT}; the record states it "
                    f"in its header, and fitting it needs an experiment with this apparatus (docs/experiment.md)")
    data = simulate(params, t, seed=args.seed, noise=not args.no_noise, driver=args.driver, experiment=exp)
    write_trial_data(data, args.out)
    rms, start = _rms_after_discard(data, ("e", "theta_sw", "a_y"))
    where = f"experiment {exp.name}, " if exp is not None else ""
    _out(f"wrote {args.out}: {where}trial {t.number}, driver {args.driver}, seed {args.seed}, "
         f"{'noise-free' if args.no_noise else 'with driver noise'}, {data.n_samples} samples at dt = {t.dt:g} s")
    if note:
        _out(note)
    _out(f"RMS from {start:g} s: e {rms['e']:.4g} m, theta_sw {rms['theta_sw']:.4g} rad, "
         f"a_y {rms['a_y']:.4g} m/s^2")
    return EXIT_OK


def _summary_lines(summary, n_drivers, exp):
    lines = [f"RMS after the discard window (identification + validation windows), mean of {n_drivers} driver(s):",
             f"  {'trial':<6}{'e [m]':>9}{'theta_sw [rad]':>16}{'a_y [m/s^2]':>13}   description"]
    for n, v in summary.items():
        lines.append(f"  {n:<6}{v['e']:>9.3f}{v['theta_sw']:>16.3f}{v['a_y']:>13.3f}   {exp.trial(n).name}")
    if 2 in summary and 3 in summary and exp.name == "niu_cole_2024":
        s2, s3 = summary[2], summary[3]
        lines.append("")
        lines.append("Trial 3 (trail d = 0.03 m: steering torque feedback) vs trial 2 (no trail):")
        for name, unit in (("e", "m"), ("theta_sw", "rad")):
            p2, p3 = _PAPER_RMS[name]
            change, measured = 100 * (s3[name] / s2[name] - 1), 100 * (p3 / p2 - 1)
            lines.append(f"  RMS {name:<8} {s2[name]:.3f} -> {s3[name]:.3f} {unit:<3} ({change:+.1f} %); "
                         f"measured group means {p2:.3f} -> {p3:.3f} {unit} ({measured:+.1f} %)")
    return lines


def _cmd_cohort(args):
    from steerfeel.cohort import make_cohort

    exp = _experiment_from_args(args)
    progress = _Progress()
    try:
        result = make_cohort(args.out, n_drivers=args.drivers, seed=args.seed, trials=args.trials,
                             noise=not args.no_noise, overwrite=args.overwrite, progress=progress, experiment=exp)
    finally:
        progress.done()
    n_trials = len(result.files) // max(len(result.params), 1)
    _out(f"wrote cohort {result.out_dir}: experiment {exp.name}, {len(result.params)} drivers x {n_trials} "
         f"trial(s) = {len(result.files)} records, seed {args.seed}")
    _out(f"  true parameters: {result.truth} and driver_XX.toml; index: {result.manifest}")
    _out(f"  unstable draws redrawn: {result.redraws}")
    for reason in result.redraw_reasons:
        _out(f"    {reason}")
    _out("")
    for line in _summary_lines(result.summary(), len(result.params), exp):
        _out(line)
    return EXIT_OK


def _read_records(paths, sampling, experiment=None):
    """Records of the files; with ``experiment``, checked against it and given its header (windows included);
    without, a record that states no windows gets those of its own experiment's trial."""
    from steerfeel.design import DEFAULT_EXPERIMENT, EXPERIMENTS, read_record, record_experiment

    out = []
    for p in paths:
        rec = read_record(p, sampling=sampling, experiment=experiment)
        if experiment is None and not rec.metadata.get("windows"):
            own = record_experiment(rec) or EXPERIMENTS[DEFAULT_EXPERIMENT]
            n = rec.metadata.get("trial")
            if n in own.trials:
                rec.metadata["windows"] = {w: list(v) for w, v in own.trial(n).windows.items()}
        out.append(rec)
    return out


def _cmd_plot(args):
    from steerfeel.plots.time_history import FIGURE_FORMATS, plot_time_histories, resolve_signals, save_figure

    _check_extension(args.out, tuple(FIGURE_FORMATS))
    check_output_file(args.out, overwrite=args.overwrite, inputs=args.files)
    window = _parse_window(args.window)
    exp = _experiment_from_args(args) if args.experiment else None
    records = _read_records(args.files, args.sampling, exp)
    fig = plot_time_histories(records, signals=args.signals, window=window)
    save_figure(fig, args.out)
    names = resolve_signals(records, args.signals)
    _out(f"wrote {args.out}: {len(records)} record(s), signals {', '.join(names)}")
    return EXIT_OK


def _cmd_params(args):
    from steerfeel.parameters import save_params

    if args.out:
        _check_extension(args.out, (".toml",))
        check_output_file(args.out, overwrite=args.overwrite, inputs=[args.params] if args.params else ())
    params = _params_from_args(args, _explicit_experiment(args))
    if args.out:
        try:
            save_params(params, args.out, name=args.set or (args.params and str(args.params)) or None)
        except OSError as exc:
            reason = exc.strerror or type(exc).__name__
            raise SteerfeelError(f"--out {args.out}: cannot write file ({reason})") from None
        _out(f"wrote {args.out}")
    else:
        _out(params.table())
    return EXIT_OK


def _cmd_demo(args):
    from steerfeel.cohort import atomic_directory, make_cohort, trial_file_name
    from steerfeel.design import DEFAULT_EXPERIMENT, EXPERIMENTS
    from steerfeel.io import read_trial_data
    from steerfeel.plots.time_history import plot_time_histories, save_figure

    cohort_experiment = EXPERIMENTS[DEFAULT_EXPERIMENT]
    out = Path(args.out)
    seed = args.seed
    n_drivers = args.drivers
    progress = _Progress()
    n_steps = n_drivers * len(DEMO_TRIALS) + len(DEMO_TRIALS)
    figures = []
    try:
        with atomic_directory(out, overwrite=True, marker=_DEMO_MARKER, also=("fit", "report")) as tmp:
            cohort = make_cohort(tmp / "cohort", n_drivers=n_drivers, seed=seed, trials=DEMO_TRIALS,
                                 progress=lambda step, total, text: progress(step, n_steps, text))
            drivers = list(cohort.params)
            for i, n in enumerate(DEMO_TRIALS):
                progress(len(cohort.files) + i + 1, n_steps, f"figure of trial {n}")
                records = [read_trial_data(cohort.out_dir / trial_file_name(d, n)) for d in drivers]
                fig = plot_time_histories(records, window="validation",
                                          title=f"trial {n}: {n_drivers} synthetic drivers, validation window")
                name = f"figure_trial_{n}.png"
                save_figure(fig, tmp / name)
                figures.append(name)
            summary = cohort.summary()
            lines = [f"steerfeel {__version__} demo: {n_drivers} synthetic drivers drawn around the default "
                     f"driver, trials {', '.join(map(str, DEMO_TRIALS))}, seed {seed}",
                     f"(unstable draws redrawn: {cohort.redraws})", ""]
            lines += _summary_lines(summary, n_drivers, cohort_experiment)
            (tmp / "summary.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
            marker = {"steerfeel_version": __version__, "seed": seed, "drivers": drivers,
                      "trials": list(DEMO_TRIALS), "figures": figures, "cohort": "cohort",
                      "summary": {str(k): v for k, v in summary.items()}}
            (tmp / _DEMO_MARKER).write_text(json.dumps(marker, indent=2) + "\n", encoding="utf-8")
    finally:
        progress.done()
    for line in lines:
        _out(line)
    example = out / "cohort" / trial_file_name(drivers[0], 3)
    _out("")
    _out(f"Files in {out}{os.sep}:")
    _out(f"  cohort{os.sep}{'':<13}{len(cohort.files)} records driver_XX_trial_N.csv, true parameters truth.csv "
         f"and driver_XX.toml, manifest.json")
    for name, n in zip(figures, DEMO_TRIALS):
        _out(f"  {name:<20}trial {n}: time histories of the {n_drivers} drivers, 240-300 s")
    _out(f"  {'summary.txt':<20}this summary")
    _out("")
    _out("Next steps:")
    _out(f"  steerfeel plot {example} --window 100:130 --out trial3.png")
    _out("  steerfeel simulate --trial 3 --set-param k_r=10 --seed 1 --out mine.csv")
    _out("  steerfeel cohort --drivers 13 --seed 1 --out cohort13")
    if args.no_fit:
        _out("Identify the eleven driver parameters from these records:")
        _out(f"  steerfeel fit {out / 'cohort'} --profile quick --workers 2 --out {out}-fit")
        return EXIT_OK
    return _demo_fit(out, dict(cohort.params), seed, profile_name=args.profile)


def _demo_fit(out, truth, seed, *, resume=False, profile_name="quick"):
    """The demo's identification: quick profile (or ci) on the embedded cohort, true vs identified."""
    from identification.fit.config import profile
    from identification.fit.runner import fit_cohort

    from steerfeel.parameters import IDENTIFIED, parameter_info

    config = profile(profile_name).replace(per_trial=False, snr=False)
    _out("")
    _out(f"Identifying the {len(truth)} driver{'s and the averaged driver' if len(truth) > 1 else ''} "
         f"({profile_name} profile, 2 workers; "
         f"{'a few minutes' if profile_name == 'quick' else 'a minute or two'}) ...")

    def progress(ev):
        if ev.get("stage") == "driver" and ev.get("event") in ("done", "failed"):
            print(f"  {ev['driver']}: {ev['event']}", file=sys.stderr, flush=True)

    fit = fit_cohort(out / "cohort", out / "fit", config=config, seed=seed, workers=2, progress=progress,
                     resume=resume)
    for driver in sorted(fit.results, key=lambda d: (d == "averaged", d)):
        res = fit.results[driver]
        _out("")
        _out(f"{driver}: true vs identified (value +- standard error)")
        _out(f"  {'parameter':12s} {'unit':10s} {'true':>10s} {'identified':>12s} {'+- se':>10s}  status")
        for name in IDENTIFIED:
            true = f"{getattr(truth[driver], name):10.4g}" if driver in truth else f"{'-':>10s}"
            status = ("unseen: kept at its start, not identified" if name in res.flags.get("unseen", ()) else
                      "at a bound" if name in res.flags.get("at_bound", ()) else "")
            _out(f"  {name:12s} {parameter_info(name)['unit']:10s} {true} {getattr(res.params, name):12.4g} "
                 f"{res.se.get(name, float('nan')):10.2g}  {status}")
        vafs = ", ".join(f"trial {n} {v['vaf_identification']:.1f} % (Box-Jenkins {v['bj_vaf_identification']:.1f}, "
                         f"validation {v['vaf_validation']:.1f})" for n, v in sorted(res.vaf.items()))
        _out(f"  VAF: {vafs}")
    for driver, msg in sorted(fit.failed.items()):
        _out(f"FAILED {driver}: {msg}")
    _out("")
    _out(f"Fit results in {out / 'fit'}{os.sep} (summary.csv, <driver>/result.json). The paper's full settings:")
    _out(f"  steerfeel fit {out / 'cohort'} --workers 2 --out {out}-fit")
    from identification.report.html import write_report

    try:
        page = write_report(out / "fit", out / "report", workers=2)
    except SteerfeelError as exc:
        _out(f"Report not written: {' '.join(str(exc).split())}")
        return 1
    _out("")
    _out(f"Report: {page}")
    _out(f"  open it in a browser: {page.absolute().as_uri()}")
    return EXIT_OK if not fit.failed else 1


# ----------------------------------------------------------------------------
# parser
# ----------------------------------------------------------------------------

_MAIN_EPILOG = """\
Start here:
  steerfeel demo                       build a small synthetic cohort, plot and summarise it

Examples:
  steerfeel simulate --trial 3 --seed 1 --out trial3.csv
  steerfeel cohort --drivers 13 --seed 1 --out cohort
  steerfeel plot cohort/driver_01_trial_3.csv --out t3.png --window validation
  steerfeel params --set cocontracted
  steerfeel fit cohort --profile quick --workers 2 --out fit
  steerfeel table fit --kind parameters --format latex
  steerfeel report fit --out fit-report
  steerfeel sensitivity --method sobol --params c_a,k_r,q_e --trial 3 --n 256 --out sens
  steerfeel sweep k_r --range 0:15:16 --trial 1 --out sweep_kr

Your own study (docs/experiment.md, "Fit your own study"):
  steerfeel experiment show > mystudy.toml             edit: car, speed, steering, trials, [logs]
  steerfeel experiment check mystudy.toml --data logs  dry run: every log read, problems listed
  steerfeel fit logs --experiment mystudy.toml --out fit

Errors are reported as one line on stderr with exit status 2.
"""

_SIMULATE_EPILOG = """\
The disturbance histories depend on --seed only (every driver sees the same
ones, as in the experiment); the driver's noise on --seed, the trial and
--driver.  Noise standard deviations are per sample at the experiment's dt
(0.01 s in niu_cole_2024).  The record's header carries the experiment, so
'steerfeel fit' uses it without being told; a parameter file's fixed
parameters must be the experiment's apparatus (or be left out).

Examples:
  steerfeel simulate --trial 3 --seed 1 --out trial3.csv
  steerfeel simulate --trial 1 --set cocontracted --seed 1 --driver D07 --out d07_t1.mat
  steerfeel simulate --trial 2 --set-param k_r=10 --set-param q_e=300 --seed 5 --no-noise --out t2.csv
  steerfeel simulate --trial 3 --params mydriver.toml --seed 1 --out t3.csv
  steerfeel simulate --experiment mystudy.toml --trial 1 --seed 1 --out mine_t1.csv
"""

_COHORT_EPILOG = """\
Per-driver values of the eleven identified parameters are drawn around the
defaults (log-normal, 25 % coefficient of variation; 10 % for the delays;
t_s normal with sd 0.15 s; clipped into the default bounds); drivers whose
closed loop is unstable in a trial are redrawn and counted.  DIR receives
driver_XX_trial_N.csv, driver_XX.toml, truth.csv and manifest.json, all at
once (it is built in a temporary directory and renamed into place).

Examples:
  steerfeel cohort --drivers 13 --seed 1 --out cohort
  steerfeel cohort --drivers 5 --seed 7 --trials 2 3 --out small
  steerfeel cohort --drivers 13 --seed 1 --out cohort --overwrite
  steerfeel cohort --experiment mystudy.toml --drivers 6 --seed 1 --out mine
"""

_PLOT_EPILOG = """\
Time histories like Figure 11 of Niu & Cole (2024): one subplot per signal,
the records overlaid and labelled with driver and trial from their headers.
The figure format follows the extension of --out (.png, .pdf, .svg).

Examples:
  steerfeel plot cohort/driver_01_trial_3.csv --out t3.png
  steerfeel plot cohort/driver_0*_trial_3.csv --signals theta_sw e --window validation --out t3.pdf
  steerfeel plot measured.csv --window 100:160 --sampling resample --out measured.svg
"""

_PARAMS_EPILOG = """\
Examples:
  steerfeel params                              table of the default parameters
  steerfeel params --set cocontracted
  steerfeel params --set-param k_r=8 --out mydriver.toml
  steerfeel params --params mydriver.toml
"""

_DEMO_EPILOG = f"""\
Builds {DEMO_DRIVERS} synthetic drivers (or --drivers N) in trials 1-3 into ./{DEMO_DIR}/ (or --out),
plots their time histories (one PNG per trial) and prints the RMS path error,
handwheel angle and lateral acceleration per trial, with the trial 2 vs
trial 3 comparison.  Then identifies every driver and the averaged driver
(the four-step procedure, quick profile, 2 workers), prints true vs identified
parameters with standard errors and VAF, and writes the HTML report of that
fit.  An earlier demo directory is replaced.

Examples:
  steerfeel demo
  steerfeel demo --out /tmp/demo --seed 7
  steerfeel demo --no-fit          cohort, figures and summary only (seconds)
"""


_FIT_EPILOG = """\
Runs the identification of Niu & Cole (2024) on every driver: Box-Jenkins fit per
trial (VAF upper bound, noise model), the four-step procedure of their Table 2
(GA with DEAP, then SLSQP), the W noise scaling, standard errors and Cramer-Rao
bounds, flags for parameters the data cannot see, per-trial parameter sets and
validation on the last minute.  With two or more drivers sharing their
disturbance histories, the averaged driver too.

Profiles (--profile):
  paper   the paper's 100 random starting points, full procedure (default)
  quick   30 individuals, 5 generations (the demo)
  ci      tiny GA and short SQP (tests)
--config FILE.toml overrides any setting of the profile (keys: see docs/fit.toml).

Results: OUT/<driver>/result.json and params.csv (averaged driver: OUT/averaged/),
OUT/summary.csv, OUT/summary.json, OUT/fit.json.  Every finished stage is
checkpointed; after an interruption, the same command with --resume continues
and gives the same numbers as an uninterrupted run.

Examples:
  steerfeel fit cohort13 --out fit13
  steerfeel fit cohort13 --out fit13 --resume
  steerfeel fit cohort13 --only driver_01,driver_02 --profile quick --workers 2 --out fit_quick
  steerfeel fit d01_t1.csv d01_t2.csv d01_t3.csv --profile ci --out fit_d01
  steerfeel fit cohort13 --scheduler tcp://10.0.0.5:8786 --out fit13
  steerfeel fit mylogs --experiment mystudy.toml --out fit_mine     (mylogs/manifest.csv: file,driver,trial)
"""


def _cost_text(value) -> str:
    try:
        return f"{float(value):.6g}"
    except (TypeError, ValueError):
        return "n/a"


def _cmd_fit(args):
    import signal

    from identification.fit.config import load_config, profile
    from identification.fit.runner import fit_cohort

    config = profile(args.profile)
    if args.config:
        config = load_config(args.config, base=config)
    if args.steps:
        try:
            steps = tuple(int(s) for s in args.steps.split(","))
        except ValueError:
            raise ParameterError(f"--steps: expected e.g. 1,2,3,4, got {args.steps!r}") from None
        try:
            config = config.replace(steps=steps)
        except ParameterError as exc:
            raise ParameterError(f"--steps: {exc}") from None
    only = [d.strip() for d in args.only.split(",") if d.strip()] if args.only else None
    if args.workers < 1:
        raise ParameterError(f"--workers: expected a positive integer, got {args.workers}")
    if args.scheduler and args.workers != 1:
        raise ParameterError("--workers and --scheduler exclude each other (the cluster has its own workers)")

    def on_term(signum, frame):  # SIGTERM: stop like Ctrl-C; finished stages are on disk
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)

    def progress(ev):
        if ev.get("event") == "start":
            print(f"{ev['driver']}: {ev['stage']} ...", file=sys.stderr, flush=True)
        elif ev.get("event") == "done" and ev.get("stage") != "driver":
            print(f"{ev['driver']}: {ev['stage']} done (cost {_cost_text(ev.get('fun'))})",
                  file=sys.stderr, flush=True)
        elif ev.get("event") == "failed":
            print(f"{ev['driver']}: FAILED: {ev['message']}", file=sys.stderr, flush=True)
        elif ev.get("event") == "done":
            print(f"{ev['driver']}: finished", file=sys.stderr, flush=True)

    try:
        fit = fit_cohort(args.data, args.out, config=config, experiment=args.experiment, seed=args.seed,
                         workers=args.workers, scheduler=args.scheduler, resume=args.resume, only=only,
                         sampling=args.sampling, progress=progress, blas_threads=args.blas_threads,
                         security=_security(args))
    except KeyboardInterrupt:
        print(f"steerfeel: interrupted; finished stages are kept in {args.out}: continue with --resume",
              file=sys.stderr)
        return 130
    exp = fit.experiment
    _out(f"experiment {exp.name} ({exp.short_hash}): trials {', '.join(map(str, fit.config.trials))}")
    for driver in sorted(fit.results, key=lambda d: (d == "averaged", d)):
        res = fit.results[driver]
        _out(f"== {driver} ==")
        _out(res.table())
        vafs = ", ".join(f"trial {n}: {v.get('vaf_identification', float('nan')):.1f} "
                         f"(BJ {v.get('bj_vaf_identification', float('nan')):.1f}, "
                         f"validation {v.get('vaf_validation', float('nan')):.1f})" for n, v in sorted(res.vaf.items()))
        _out(f"VAF [%] single set, identification window: {vafs}")
        if res.flags.get("unseen"):
            _out(f"not pinned down by these data (kept at their start values, not identified): "
                 f"{', '.join(res.flags['unseen'])}")
        for pair in res.flags.get("correlated") or ():
            _out(pair["message"])
        if res.flags.get("snr"):
            _out(res.flags["snr"])
        for n, stds in sorted((res.experiment.get("record_stds") or {}).items()):
            _out(f"trial {n}: disturbance std estimated from the record (std = 'record'): "
                 + ", ".join(f"{k} {v:.4g}" for k, v in stds.items()))
        _out(f"W: {res.flags.get('W_scaling', '')}")
        _out()
    for note in fit.notes:
        _out(f"note: {note}")
    if fit.resumed:
        _out(f"kept from the interrupted run: {', '.join(fit.resumed)}")
    for driver, msg in sorted(fit.failed.items()):
        _out(f"FAILED {driver}: {msg}")
    _out(f"results in {fit.out_dir}/ (summary.csv, <driver>/result.json)")
    return EXIT_OK if not fit.failed else 1


_REPORT_EPILOG = """\
Writes DIR/index.html, one page without external resources (figures embedded)
with the fit's settings, notes, the flags of every driver (unseen, at a bound,
unstable, failed), the paper tables and the figures of Niu & Cole (2024):
VAF (Figure 6), parameter sets (7), noise against RMS muscle torque (8), SNR
parameter sets (9), validation VAF (10), time histories (11), frequency
responses and sensitivity results where available.  Every figure is also in
DIR/figures/ as PNG and PDF; a figure that fails is listed in the page and in
DIR/figures/error.txt, the others are written.  The records of the fit are
found through RESULTS/fit.json; without them the time histories and Figure 8
are left out with a note.  DIR is built aside and moved into place.

Examples:
  steerfeel report fit13 --out report13
  steerfeel report fit13 --out report13 --sensitivity sens13 --workers 2
"""


def _cmd_report(args):
    from identification.report.html import write_report

    page = write_report(args.results, args.out, sensitivity_dir=args.sensitivity, workers=args.workers)
    _out(f"Report: {page}")
    _out(f"  open it in a browser: {page.absolute().as_uri()}")
    return EXIT_OK


_LANECHANGE_EPILOG = """\
examples:
  steerfeel lanechange fit drive.csv --model donges --method indirect
  steerfeel lanechange fit drive.mat --model mcruer --method direct --json

The log needs columns time [s], lane [m] (desired lateral position), wind [rad]
(disturbance at the plant input), error [m] (lane minus vehicle position) and
theta_sw [rad]. The sample period is the mean time step (the jitter is
reported). The plant is the papers' K_S = 73, d_S = 40 double integrator.
There is no --experiment here: an experiment describes the neuromuscular
model's apparatus and trials (car, steering system, disturbance filters), and
the lane-change models drive a different, fixed plant with no such parameters. The
model is fitted on the record after the first lane changes, and its ME is
cross-validated on two folds (closed loop; open loop too for --method direct).
"""


_LANECHANGE_STUDY_EPILOG = """\
examples:
  steerfeel lanechange study --paper 001 --family multiloop --out study001 --workers 2
  steerfeel lanechange study --paper 000 --family single --drivers 4 --scenarios 1,3,4 --out s000
  steerfeel lanechange study --paper 001 --family multiloop --out study001 --workers 2 --resume

Each (driver, scenario, model, method) is written to DIR/tasks/ as soon as it is
done; --resume skips those. DIR/summary.md and summary.tex hold the mean ME per
scenario (closed-loop unstable models counted, never averaged in), and
DIR/figures/ the ME bars, parameter plots and validation time histories.
"""


def _cmd_lanechange_study(args):
    from identification.engine.parallel import make_engine
    from identification.lanechange.study import DESIGNS, StudySpec, run_study, write_report

    try:
        scenarios = tuple(int(v) for v in args.scenarios.split(","))
    except ValueError:
        raise ParameterError(f"--scenarios: expected e.g. 1,2,3,4; got {args.scenarios!r}") from None
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ParameterError(f"--duration: expected a positive number of seconds, got {args.duration}")
    n = DESIGNS[args.paper]["n_drivers"] if args.drivers is None else args.drivers
    spec = StudySpec(paper=args.paper, family=args.family, n_drivers=n, scenarios=scenarios, seed=args.seed,
                     duration=args.duration)

    def progress(done, total, name, seconds):
        print(f"[{done}/{total}] {name}: {seconds:.1f} s", file=sys.stderr, flush=True)

    with make_engine(workers=args.workers, scheduler=args.scheduler, blas_threads=args.blas_threads,
                     security=_security(args)) as engine:
        summary = run_study(spec, args.out, engine=engine, resume=args.resume, progress=progress)
    write_report(args.out)
    from identification.lanechange.study import summary_markdown

    print(summary_markdown(summary), end="")
    print(f"tables and figures: {args.out}/summary.md, summary.tex, figures/", file=sys.stderr)
    return EXIT_OK


def _cmd_lanechange_help(args):
    args.lanechange_parser.print_help(sys.stderr)
    return EXIT_USAGE


def _parse_delays(text):
    try:
        lo, hi = (int(v) for v in text.split(","))
    except ValueError:
        raise ParameterError(f"--delays: expected LO,HI in samples, e.g. 0,100; got {text!r}") from None
    if not 0 <= lo <= hi:
        raise ParameterError(f"--delays: expected 0 <= LO <= HI, got {text!r}")
    return lo, hi


def _cmd_lanechange_fit(args):
    from identification.lanechange.fit import LaneChangeConfig, cross_validate, fit_lanechange, prepare

    from steerfeel.io import read_lanechange_data

    if args.delay_step < 1:
        raise ParameterError(f"--delay-step: expected an integer >= 1, got {args.delay_step}")
    if args.removed < 0:
        raise ParameterError(f"--removed: expected an integer >= 0, got {args.removed}")
    cfg = LaneChangeConfig(delays=_parse_delays(args.delays), delay_step=args.delay_step, n_removed=args.removed)
    record = read_lanechange_data(args.file, sampling=args.sampling)
    data = prepare(record, n_removed=args.removed)
    fit = fit_lanechange(data, model=args.model, method=args.method, config=cfg)
    cv = cross_validate(data, model=args.model, method=args.method, config=cfg)
    out = {"file": str(args.file), "model": fit.model, "method": fit.method, "params": fit.params,
           "delay_steps": fit.delay_steps, "at_delay_bound": fit.at_delay_bound, "Ts": fit.Ts, "sampling_jitter": data.jitter,
           "continuous": fit.continuous, "stable": fit.stable, "spectral_radius": fit.spectral_radius,
           "me": cv.me["closed"], "me_open_loop": cv.me["open"] if fit.method == "direct" else None,
           "me_train": fit.me_train, "n_unstable_folds": cv.n_unstable}
    from identification.lanechange.fit import _jsonable

    out = _jsonable(out)
    if args.json:
        print(json.dumps(out, allow_nan=False))
        return EXIT_OK

    def fmt(v):
        return "unstable" if v is None else f"{100.0 * v:.2f} %"

    print(f"{args.file}: {fit.model} model, {fit.method} identification "
          f"(Ts = {fit.Ts * 1e3:.3f} ms, jitter {100 * data.jitter:.2g} %)")
    for k, v in fit.params.items():
        print(f"  {k:8s} {v: .6g}")
    bound = " -- at the end of the scanned range: widen --delays" if fit.at_delay_bound else ""
    print(f"  delay    {fit.delay_steps} samples ({fit.delay_steps * fit.Ts:.3f} s){bound}")
    c = fit.continuous
    if c.get("exists"):
        print("  continuous equivalent: " + ", ".join(f"{k} = {v:.4g}" for k, v in c.items()
                                                     if k != "exists" and v is not None))
    else:
        print(f"  continuous equivalent: none ({c.get('reason')})")
    print(f"  closed loop with the plant: {'stable' if fit.stable else 'UNSTABLE'} "
          f"(spectral radius {fit.spectral_radius:.6f})")
    m = cv.me["closed"]
    print(f"  2-fold ME, closed loop: error {fmt(m['error'])}, theta_sw {fmt(m['theta_sw'])}, mean {fmt(m['mean'])}")
    if fit.method == "direct":
        print(f"  2-fold ME, open loop:   theta_sw {fmt(cv.me['open']['theta_sw'])}")
    return EXIT_OK


_TABLE_EPILOG = """\
Tables of a fit directory (written by 'steerfeel fit'), as in Niu & Cole (2024):
  parameters  Table 3 layout: unit, n, mean and std over the individual drivers
              (unseen estimates left out, n shown), the averaged driver, literature
  drivers     every driver's set, value +- standard error, marks u unseen, b at bound
  vaf         VAF per driver and trial: Box-Jenkins, single set, per-trial sets,
              validation
  snr         the SNR parameters of section 5 per driver (a note when there are none)
  all         all of them (default), one after the other
Numbers are rounded from their standard errors (LaTeX, Markdown); CSV is unrounded.
LaTeX needs \\usepackage{booktabs,siunitx}; literature cells are \\cite{KEY}.
--literature FILE: your own literature file (columns parameter, unit, low, high,
value, source, citation; SI units) instead of the shipped one (docs/tables.md).

Examples:
  steerfeel table fit13
  steerfeel table fit13 --kind parameters --format latex --out table3.tex
  steerfeel table fit13 --kind parameters --sets snr --format latex
  steerfeel table fit13 --kind vaf --format csv --out vaf.csv
  steerfeel table fit13 --kind parameters --literature mylit.csv
"""

_TABLE_HEADINGS = {"parameters": "Parameters", "drivers": "Parameter sets per driver", "vaf": "VAF",
                   "snr": "SNR parameters"}


def _cmd_table(args):
    from identification.report import tables

    results = tables.load_results(args.results)
    literature = tables.load_literature(args.literature) if args.literature else None
    kinds = tables.KINDS if args.kind == "all" else (args.kind,)
    makers = {"parameters": lambda: tables.parameter_table(results, fmt=args.format, literature=literature,
                                                           sets=args.sets),
              "drivers": lambda: tables.driver_table(results, fmt=args.format, sets=args.sets),
              "vaf": lambda: tables.vaf_table(results, fmt=args.format),
              "snr": lambda: tables.snr_table(results, fmt=args.format)}
    parts = []
    for kind in kinds:
        text = makers[kind]()
        if len(kinds) > 1:
            heading = _TABLE_HEADINGS[kind]
            text = {"latex": f"% {heading}\n", "markdown": f"## {heading}\n\n", "csv": f"# {kind}\n"}[args.format] + text
        parts.append(text)
    text = tables.experiment_line(results, fmt=args.format) + "\n".join(parts)
    if not args.out:
        sys.stdout.write(text)
        return EXIT_OK
    from steerfeel.io import atomic_write_text

    check_output_file(args.out, overwrite=args.overwrite, inputs=tables.input_files(args.results, args.literature))
    atomic_write_text(args.out, text)
    _out(f"wrote {args.out}")
    return EXIT_OK


_EXPERIMENT_EPILOG = """\
An experiment is the study as data: the apparatus (car, speed, steering system,
muscle constants), the trials (trail, dt, duration, windows, disturbance filters
and stds), the fit's trials and cut-offs, optional search bounds, and how raw
simulator logs are read.  Every key is documented in docs/experiment.md, with
the walk-through "Fit your own study".  Commands take it with --experiment
NAME|FILE.toml (default niu_cole_2024, the paper's).

Examples:
  steerfeel experiment show > mystudy.toml          the paper's experiment: the template to edit
  steerfeel experiment check mystudy.toml           what it implies, and every problem
  steerfeel experiment check mystudy.toml --data logs/   the dry run before a fit: read every log
  steerfeel experiment show | steerfeel experiment check -
"""


def _cmd_experiment_help(args):
    args.experiment_parser.print_help(sys.stderr)
    return EXIT_USAGE


def _cmd_experiment_show(args):
    from steerfeel.design import DEFAULT_EXPERIMENT, experiment

    try:
        exp = experiment(args.name or DEFAULT_EXPERIMENT)
    except ParameterError as exc:
        raise ParameterError(f"experiment show: {exc}") from None
    sys.stdout.write(exp.to_toml())
    return EXIT_OK


def _load_experiment_file(name):
    """(experiment or None, problems) of FILE or '-' (stdin)."""
    from steerfeel.design import Experiment, ExperimentError

    try:
        if name == "-":
            exp = Experiment.from_text(sys.stdin.read(), source="<stdin>")
        else:
            exp = Experiment.from_toml(Path(name))
    except ExperimentError as exc:
        return None, exc.problems
    return exp, []


def _experiment_report(exp) -> list:
    imp = exp.implications()
    lines = [f"experiment {exp.name} ({exp.short_hash}): {len(exp.trials)} trial(s) at dt = {exp.dt:g} s; fit "
             f"trials {', '.join(map(str, exp.fit_trials))}; SNR trials "
             f"{', '.join(map(str, exp.snr_trials)) or 'none (the SNR stage is skipped)'}",
             f"  car: U = {exp.apparatus['U']:g} m/s, steady-state yaw-rate gain {imp['yaw_rate_gain']:.4g} 1/s per "
             f"road-wheel angle ({imp['yaw_rate_gain_handwheel']:.4g} 1/s per handwheel angle, G = "
             f"{exp.apparatus['G']:g}), understeer gradient {imp['understeer_gradient']:.4g} rad/(m/s^2)"
             + (f", characteristic speed {imp['characteristic_speed']:.4g} m/s" if "characteristic_speed" in imp
                else f", critical speed {imp['critical_speed']:.4g} m/s" if "critical_speed" in imp else "")]
    modes = ", ".join(f"{f:.3g} Hz (damping ratio {z:.2f})" for f, z in imp["steering_modes"])
    lines.append(f"  passive steering system (hands off, vehicle held straight): modes at {modes}")
    for n, t in imp["trials"].items():
        dists = []
        for d in t["disturbances"]:
            lo, hi = d["band"]
            rms = "estimated from each record" if d["design_rms"] is None else f"design RMS {d['design_rms']:.4g}"
            dists.append(f"{d['input']} ({rms}, -3 dB band {lo:.3g}-{hi:.3g} Hz)")
        role = ", ".join(r for r, on in (("fit", t["fit"]), ("SNR", t["snr"])) if on) or "not fitted"
        stab = (f"default driver stable (spectral radius {t['spectral_radius']:.6f})" if t["stable"] else
                f"WARNING: default driver unstable: {t['reason']}")
        lines.append(f"  trial {n} [{role}; f_c {t['cutoff']:g} Hz]: {'; '.join(dists)}; {stab}"
                     + (f" ({t['note']})" if t.get("note") else ""))
    if exp.logs is not None:
        ch = ", ".join(f"{k} <- {c.column!r} [{c.unit}]" + (" x -1" if c.sign < 0 else "")
                       + (f" x {c.scale:g}" if c.scale != 1 else "") for k, c in exp.logs.channels.items())
        lines.append(f"  raw logs: {ch}; offsets removed: {', '.join(exp.logs.offsets) or 'none'}")
    return lines


def _cmd_experiment_check(args):
    exp, problems = _load_experiment_file(args.file)
    if exp is None:
        for p in problems:
            print(f"steerfeel: error: {' '.join(p.split())}", file=sys.stderr)
        return EXIT_USAGE
    for line in _experiment_report(exp):
        _out(line)
    if not args.data:
        _out("usable: yes")
        return EXIT_OK
    from steerfeel.design import check_data

    rows = check_data(exp, args.data, sampling=args.sampling)
    bad = [r for r in rows if r["problem"]]
    _out(f"data {args.data}: {len(rows) - len(bad)} of {len(rows)} file(s) usable")
    for r in rows:
        if r["problem"]:
            continue
        bits = []
        log = r["log"]
        if log:
            up, down = log["ratio"]
            how = "kept" if (up, down) == (1, 1) else f"decimated by {down}" if up == 1 else f"resampled {up}/{down}"
            bits.append(f"log every {log['log_dt']:.6g} s (jitter {100 * log['jitter']:.2g} %"
                        + (", resampled" if log["action"] == "resample" else "") + f"), {how}")
            if log["offsets"]:
                bits.append("offsets removed " + ", ".join(f"{k} {v:.4g}" for k, v in log["offsets"].items()))
            if log["absent"]:
                bits.append(f"absent (zero): {', '.join(log['absent'])}")
        rms = []
        for name, v in r["rms"].items():
            design = r["design_rms"].get(name)
            rms.append(f"{name} {v:.4g}" + (f" (design {design:.4g}, x{v / design:.2f})" if design else ""))
        bits.append("RMS over the identification window: " + ", ".join(rms))
        if r["record_stds"]:
            bits.append("std = 'record' -> " + ", ".join(f"{k} {v:.4g}" for k, v in r["record_stds"].items()))
        _out(f"  {r['driver']} trial {r['trial']} ({Path(r['file']).name}): " + "; ".join(bits))
    for r in bad:
        print(f"steerfeel: error: {r['problem']}", file=sys.stderr)
    if bad:
        return EXIT_USAGE
    _out("usable: yes")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``steerfeel`` command."""
    from steerfeel.parameters import PARAMETER_SETS

    sets = ", ".join(PARAMETER_SETS)
    parser = _Parser(prog="steerfeel", formatter_class=_Formatter, allow_abbrev=False,
                     description="Neuromuscular LQG driver steering model with torque feedback "
                                 "(Niu & Cole 2024): simulate, cohorts, plots, identification.",
                     epilog=_MAIN_EPILOG)
    parser.add_argument("--version", action="version", version=f"steerfeel {__version__}")
    parser.add_argument("--blas-threads", type=_count_type, default=1, metavar="N",
                        help="BLAS/OpenMP threads of this process and of every worker (default 1: the same seed "
                             "gives the same numbers whatever the shell's OPENBLAS_NUM_THREADS and the number of "
                             "workers; give it before the command)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def add(name, help_, epilog):
        return sub.add_parser(name, help=help_, description=help_[0].upper() + help_[1:] + ".",
                              epilog=epilog, formatter_class=_Formatter, allow_abbrev=False)

    def experiment_option(p, what="the apparatus and trials"):
        p.add_argument("--experiment", metavar="NAME|FILE.toml",
                       help=f"the experiment: {what} (default niu_cole_2024; docs/experiment.md)")

    def param_options(p):
        g = p.add_mutually_exclusive_group()
        g.add_argument("--params", metavar="FILE.toml", help="parameter file (TOML, as written by 'params --out')")
        g.add_argument("--set", metavar="NAME", help=f"named parameter set ({sets})")
        p.add_argument("--set-param", metavar="NAME=VALUE", action="append", default=[],
                       help="change one parameter (SI units; repeatable)")

    p = add("simulate", "simulate one driver in one trial and write the record", _SIMULATE_EPILOG)
    p.add_argument("--trial", type=int, required=True, metavar="N",
                   help="trial of the experiment (niu_cole_2024: 1, 2, 3; 4, 5 are trial-3 variants)")
    experiment_option(p)
    param_options(p)
    p.add_argument("--seed", type=_seed_type, required=True, metavar="S", help="random seed (disturbances and noise)")
    p.add_argument("--driver", default="default", metavar="ID", help="driver id for the header and noise seed")
    p.add_argument("--no-noise", action="store_true", help="noise-free (deterministic) response")
    p.add_argument("--out", required=True, metavar="FILE", help="output file, .csv or .mat")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=_cmd_simulate)

    p = add("cohort", "simulate a synthetic cohort of drivers in the trials", _COHORT_EPILOG)
    p.add_argument("--drivers", type=_drivers_type, default=13, metavar="N",
                   help=f"number of drivers (default 13, at most {MAX_DRIVERS})")
    p.add_argument("--seed", type=_seed_type, required=True, metavar="S", help="random seed")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (must not exist or be empty)")
    p.add_argument("--trials", type=int, nargs="+", default=None, metavar="N",
                   help="trials (default the experiment's fit trials: 1 2 3 in niu_cole_2024)")
    experiment_option(p)
    p.add_argument("--no-noise", action="store_true", help="noise-free responses")
    p.add_argument("--overwrite", action="store_true", help="replace an existing cohort directory")
    p.set_defaults(func=_cmd_cohort)

    p = add("plot", "plot time histories of trial records", _PLOT_EPILOG)
    p.add_argument("files", nargs="+", metavar="FILE", help="trial records (.csv or .mat)")
    p.add_argument("--out", required=True, metavar="FIGURE", help="figure file (.png, .pdf, .svg)")
    p.add_argument("--signals", nargs="+", metavar="NAME",
                   help="signals to plot (default theta_sw r T_d e, leaving out absent or all-zero ones)")
    p.add_argument("--window", metavar="W", help="identification, validation or START:END in s (default: all)")
    p.add_argument("--sampling", choices=("auto", "mean", "resample"), default=None,
                   help="force the time base: mean time step or resampling (default: by jitter)")
    experiment_option(p, "the records are checked against it and take its windows where they state none "
                         "(default: each record's own)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=_cmd_plot)

    p = add("params", "show or write a parameter set", _PARAMS_EPILOG)
    experiment_option(p, "its apparatus gives the fixed parameters")
    param_options(p)
    p.add_argument("--out", metavar="FILE.toml", help="write the parameters as TOML instead of printing")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=_cmd_params)

    p = add("fit", "identify driver parameters from trial records", _FIT_EPILOG)
    p.add_argument("data", nargs="+", metavar="DATA", help="a cohort directory (manifest.json) or trial files")
    p.add_argument("--out", required=True, metavar="RESULTS", help="results directory")
    p.add_argument("--profile", default="paper", metavar="NAME", help="paper (default), quick or ci")
    p.add_argument("--config", metavar="FILE.toml", help="settings overriding the profile")
    p.add_argument("--experiment", metavar="NAME|FILE.toml",
                   help="the experiment (default: the one the cohort or its records carry, else niu_cole_2024; "
                        "needed to read raw logs listed in a manifest.csv)")
    p.add_argument("--only", metavar="DRIVER,...", help="fit only these drivers")
    p.add_argument("--steps", metavar="1,2,3,4", help="steps of the single-set procedure (default all)")
    p.add_argument("--sampling", choices=("auto", "mean", "resample"), default=None,
                   help="force the time base of the records (default: by jitter)")
    p.add_argument("--workers", type=_workers_type, default=1, metavar="N", help="local worker processes (default 1)")
    _scheduler_options(p)
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in RESULTS")
    p.add_argument("--seed", type=_seed_type, default=0, metavar="S", help="random seed of the fit (default 0)")
    p.set_defaults(func=_cmd_fit)

    p = add("table", "paper tables of a fit: parameters (Table 3), drivers, VAF, SNR", _TABLE_EPILOG)
    p.add_argument("results", metavar="RESULTS", help="results directory of 'steerfeel fit'")
    p.add_argument("--format", default="markdown", choices=("latex", "markdown", "csv"),
                   help="output format (default markdown)")
    p.add_argument("--kind", default="all", choices=("parameters", "drivers", "vaf", "snr", "all"),
                   help="which table (default all)")
    p.add_argument("--sets", default="single", choices=("single", "snr"),
                   help="parameter sets of the parameters and drivers tables: the single sets (default) or "
                        "the SNR re-identification (section 5, the paper's Table 3)")
    p.add_argument("--literature", metavar="FILE", help="literature file (CSV) instead of the shipped one")
    p.add_argument("--out", metavar="FILE", help="write to FILE instead of stdout")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing --out file (never one the fit made or read)")
    p.set_defaults(func=_cmd_table)

    p = add("report", "the report of a fit: one self-contained HTML page with every table and figure",
            _REPORT_EPILOG)
    p.add_argument("results", metavar="RESULTS", help="results directory of 'steerfeel fit'")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="report directory (new, empty, or an earlier report, which is replaced)")
    p.add_argument("--sensitivity", metavar="DIR",
                   help="sensitivity results to include (default RESULTS/sensitivity when present)")
    p.add_argument("--workers", type=_workers_type, default=1, metavar="N",
                   help="local worker processes for the frequency-response bands (default 1)")
    p.set_defaults(func=_cmd_report)

    p = add("lanechange", "lane-change driver models (McRuer, Donges): fit a log", _LANECHANGE_EPILOG)
    lsub = p.add_subparsers(dest="lanechange_command", metavar="SUBCOMMAND", parser_class=_Parser)
    q = lsub.add_parser("fit", help="identify a McRuer or Donges model from a lane-change log",
                        description="Identify a McRuer or Donges driver model from a lane-change log "
                                    "(columns time, lane, wind, error, theta_sw; .csv or .mat).",
                        epilog=_LANECHANGE_EPILOG, formatter_class=_Formatter, allow_abbrev=False)
    q.add_argument("file", metavar="FILE", help="lane-change log (.csv or .mat)")
    q.add_argument("--model", required=True, choices=("donges", "mcruer", "mcruer1"), help="driver model")
    q.add_argument("--method", required=True, choices=("indirect", "direct"),
                   help="indirect (closed loop with the known plant) or direct (open loop)")
    q.add_argument("--delays", default="0,100", metavar="LO,HI",
                   help="driver delays scanned [samples] (default 0,100)")
    q.add_argument("--delay-step", type=int, default=5, metavar="K",
                   help="coarse step of the indirect delay scan (1: exhaustive; default 5)")
    q.add_argument("--removed", type=int, default=2, metavar="N",
                   help="lane changes removed at the start (default 2)")
    q.add_argument("--sampling", choices=("auto", "mean", "resample"), default=None,
                   help="force the time base (default: the mean time step, jitter reported)")
    q.add_argument("--json", action="store_true", help="one JSON object on stdout instead of a table")
    q.set_defaults(func=_cmd_lanechange_fit)
    q = lsub.add_parser("study", help="re-run paper 000's or 001's comparison on a synthetic cohort",
                        description="Re-run paper 000's (Donges vs McRuer, indirect) or 001's (direct vs "
                                    "indirect McRuer) comparison on a virtual cohort: every driver and "
                                    "scenario, 2-fold cross-validation, tables and figures.",
                        epilog=_LANECHANGE_STUDY_EPILOG, formatter_class=_Formatter, allow_abbrev=False)
    q.add_argument("--paper", required=True, choices=("000", "001"), help="which comparison")
    q.add_argument("--family", required=True, choices=("single", "multiloop"), help="virtual-driver family")
    q.add_argument("--drivers", type=int, default=None, metavar="N",
                   help="cohort size (default the paper's: 12 for 000, 23 for 001)")
    q.add_argument("--scenarios", default="1,2,3,4", metavar="LIST", help="wind scenarios (default 1,2,3,4)")
    q.add_argument("--duration", type=float, default=200.0, metavar="S", help="record length [s] (default 200)")
    q.add_argument("--out", required=True, metavar="DIR", help="study directory (tasks, tables, figures)")
    q.add_argument("--workers", type=_workers_type, default=1, metavar="N", help="local worker processes (default 1)")
    _scheduler_options(q)
    q.add_argument("--resume", action="store_true", help="continue an interrupted study in DIR")
    q.add_argument("--seed", type=_seed_type, default=0, metavar="S", help="the one seed (default 0)")
    q.set_defaults(func=_cmd_lanechange_study)
    p.set_defaults(func=_cmd_lanechange_help, lanechange_parser=p)

    p = add("sweep", "RMS metrics against one parameter, per trial (CSV, figure, table)", _SWEEP_EPILOG)
    p.add_argument("param", metavar="PARAM", help="a DriverParams field (k_r, q_e, U, G, k_t ...) or the trail d")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--range", metavar="LO:HI[:N]", help="N evenly spaced values from LO to HI (default N = 11)")
    g.add_argument("--values", metavar="V1,V2,...", help="explicit values (SI units)")
    p.add_argument("--log", action="store_true", help="with --range: geometric spacing (LO > 0)")
    p.add_argument("--trial", type=int, nargs="+", default=None, metavar="N",
                   help="trials (default the experiment's fit trials: 1 2 3 in niu_cole_2024)")
    experiment_option(p)
    param_options(p)
    p.add_argument("--method", choices=("simulation", "stationary"), default="simulation",
                   help="simulation: seeded records, RMS after the first 60 s (default); stationary: exact "
                        "steady-state RMS")
    p.add_argument("--seed", type=_seed_type, default=0, metavar="S", help="first simulation seed (default 0)")
    p.add_argument("--seeds", type=_seeds_type, default=1, metavar="N",
                   help="number of seeds S..S+N-1 averaged (default 1)")
    p.add_argument("--workers", type=_workers_type, default=1, metavar="N", help="local worker processes (default 1)")
    p.add_argument("--out", default=None, metavar="DIR", help="output directory (default ./sweep_PARAM)")
    p.add_argument("--overwrite", action="store_true", help="replace sweep.csv and sweep.png of an earlier sweep")
    p.set_defaults(func=_cmd_sweep)

    p = add("sensitivity", "global (Sobol', Morris) and local sensitivity, identifiability", _SENSITIVITY_EPILOG)
    p.add_argument("--method", required=True, choices=("sobol", "morris", "local", "identifiability"),
                   help="analysis (see below)")
    p.add_argument("--params", metavar="A,B,...", help="parameters to vary (default the eleven identified)")
    p.add_argument("--range", action="append", default=[], metavar="NAME=LO:HI[:log]",
                   help="range of one parameter [SI] (default its bounds; repeatable)")
    p.add_argument("--trial", type=int, nargs="+", default=[3], metavar="N", help="trials (default 3)")
    experiment_option(p, "the apparatus and trials; --data records are checked against it")
    p.add_argument("--outputs", nargs="+", metavar="Q",
                   help="rms_e rms_theta_sw rms_T_a margin cost driver_mag (default the first four, "
                        "and cost with --data)")
    p.add_argument("--omega", type=float, nargs="+", metavar="W", help="frequencies of driver_mag [rad/s]")
    p.add_argument("--data", nargs="+", metavar="FILE", help="trial records: the cost output, identifiability")
    p.add_argument("--prewhiten", action="store_true",
                   help="Box-Jenkins noise models for --data (quick profile); default: no prewhitening")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--base", metavar="FILE.toml", help="base parameter file (values of everything not varied)")
    g.add_argument("--set", metavar="NAME", help=f"named base parameter set ({sets})")
    p.add_argument("--set-param", metavar="NAME=VALUE", action="append", default=[],
                   help="change one base parameter (SI units; repeatable)")
    p.add_argument("--n", type=_int_type(1, "positive", MAX_SENSITIVITY_N), default=None, metavar="N",
                   help=f"Sobol' base samples (power of 2, default 256) or Morris trajectories (default 20); at most "
                        f"{MAX_SENSITIVITY_N}")
    p.add_argument("--second-order", action="store_true", help="sobol: also second-order indices")
    p.add_argument("--unstable", choices=("drop", "clip"), default="drop",
                   help="treatment of unstable samples (default drop)")
    p.add_argument("--seed", type=_seed_type, default=0, metavar="S", help="the one seed (default 0)")
    p.add_argument("--workers", type=_workers_type, default=1, metavar="N", help="local worker processes (default 1)")
    _scheduler_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--resume", action="store_true", help="continue an interrupted analysis in DIR")
    p.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier analysis in DIR")
    p.set_defaults(func=_cmd_sensitivity)

    p = add("experiment", "show an experiment as TOML, or check one (and its data)", _EXPERIMENT_EPILOG)
    esub = p.add_subparsers(dest="experiment_command", metavar="SUBCOMMAND", parser_class=_Parser)
    q = esub.add_parser("show", help="print an experiment as TOML (the paper's by default: the template to edit)",
                        description="Print an experiment as TOML: a named one (default niu_cole_2024) or a "
                                    "file, normalised, every apparatus field with its unit.",
                        epilog=_EXPERIMENT_EPILOG, formatter_class=_Formatter, allow_abbrev=False)
    q.add_argument("name", nargs="?", metavar="NAME|FILE.toml", help="experiment (default niu_cole_2024)")
    q.set_defaults(func=_cmd_experiment_show)
    q = esub.add_parser("check", help="validate an experiment file, print what it implies; --data: read every log",
                        description="Validate an experiment file and print what it implies: the car's "
                                    "steady-state yaw-rate gain and understeer gradient, the passive steering "
                                    "system's modes, each disturbance's design RMS and bandwidth, and whether "
                                    "the default driver is stable in each trial.  Exit 0 when usable, 2 with "
                                    "one line per problem otherwise.",
                        epilog=_EXPERIMENT_EPILOG, formatter_class=_Formatter, allow_abbrev=False)
    q.add_argument("file", metavar="FILE.toml", help="experiment file, or - for standard input")
    q.add_argument("--data", metavar="DIR",
                   help="a cohort directory (manifest.csv of raw logs, or manifest.json): read every file through "
                        "the experiment and report its sampling, offsets, RMS against the design RMS, and problems")
    q.add_argument("--sampling", choices=("auto", "mean", "resample"), default=None,
                   help="force the time base of the logs (default: by jitter)")
    q.set_defaults(func=_cmd_experiment_check)
    p.set_defaults(func=_cmd_experiment_help, experiment_parser=p)

    p = add("demo", "build, plot and summarise a small synthetic cohort", _DEMO_EPILOG)
    p.add_argument("--out", default=DEMO_DIR, metavar="DIR", help=f"output directory (default ./{DEMO_DIR})")
    p.add_argument("--seed", type=_seed_type, default=DEMO_SEED, metavar="S", help=f"random seed (default {DEMO_SEED})")
    p.add_argument("--drivers", type=_drivers_type, default=DEMO_DRIVERS, metavar="N",
                   help=f"synthetic drivers (default {DEMO_DRIVERS}; the averaged driver needs 2 or more)")
    p.add_argument("--no-fit", action="store_true", help="simulate and plot only (skip the identification)")
    p.add_argument("--profile", choices=("quick", "ci"), default="quick",
                   help="identification settings: quick (default, a few minutes) or ci (the tests' tiny GA and "
                        "short SQP: a minute or two, rougher estimates)")
    p.set_defaults(func=_cmd_demo)
    return parser


_SWEEP_EPILOG = """\
Varies one parameter in the default driver (or --params/--set/--set-param) and
reports, per value and trial, the RMS path error e [m], handwheel angle
theta_sw [rad], muscle activation torque T_a [N m] and lateral acceleration
a_y [m/s^2].  PARAM is any DriverParams field or the trail d (replacing each
trial's own).  --method simulation (default) computes them as 'steerfeel
cohort' does: seeded records with driver noise, RMS after the first 60 s, mean
over --seeds; --method stationary gives their exact steady-state values.
Unstable closed loops are reported as such (status column, NaN metrics).
DIR receives sweep.csv and sweep.png (each written atomically).

Examples:
  steerfeel sweep d --range 0:0.06:13 --trial 2 3 --seeds 5 --out trail
  steerfeel sweep k_r --values 0,5,10,20,100,500 --trial 1 --method stationary
  steerfeel sweep q_e --range 1:1000:13 --log --set-param k_r=8 --out qe
  steerfeel sweep U --range 10:30:9 --trial 3
  steerfeel sweep t_s --range=-1:2:7 --trial 2      (write --range=LO:HI when LO < 0)
"""


def _sweep_values(args):
    """The swept values from --range LO:HI[:N] (linear or --log) or --values V1,V2,..."""
    import numpy as np

    if args.values is not None:
        if args.log:
            raise ParameterError("--log: only with --range")
        try:
            values = [float(v) for v in args.values.split(",")]
        except ValueError:
            raise ParameterError(f"--values: expected numbers separated by commas, got {args.values!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ParameterError(f"--values: expected finite numbers, got {args.values!r}")
        if len(values) > MAX_SWEEP_VALUES:
            raise ParameterError(f"--values: at most {MAX_SWEEP_VALUES} values, got {len(values)}")
        return values
    parts = args.range.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2]) if len(parts) == 3 else 11
    except ValueError:
        raise ParameterError(f"--range: expected LO:HI or LO:HI:N (N an integer), got {args.range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"--range: need finite LO < HI, got {args.range!r}")
    if n < 2:
        raise ParameterError(f"--range: need N >= 2 values, got {args.range!r}")
    if n > MAX_SWEEP_VALUES:
        raise ParameterError(f"--range: at most {MAX_SWEEP_VALUES} values, got {n}")
    if args.log:
        if lo <= 0:
            raise ParameterError(f"--range with --log: need LO > 0, got {args.range!r}")
        return [float(v) for v in np.geomspace(lo, hi, n)]
    return [float(v) for v in np.linspace(lo, hi, n)]


def _cmd_sweep(args):
    from steerfeel.plots.time_history import save_figure
    from steerfeel.sweep import sweep, sweep_parameter_info
    from steerfeel.plots.sweep import plot_sweep, write_sweep_csv

    sweep_parameter_info(args.param)  # unknown PARAM: one line, before any work
    values = _sweep_values(args)
    exp = _experiment_from_args(args)
    trials = _numeric_trials(args.trial or exp.fit_trials, exp)
    params = _params_from_args(args, _explicit_experiment(args))
    out = Path(args.out if args.out is not None else f"sweep_{args.param}")
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out}: exists and is not a directory")
    if out.is_dir():
        for name in ("sweep.csv", "sweep.png"):
            check_output_file(out / name, overwrite=args.overwrite)
    from identification.engine.parallel import make_engine

    # serial or local workers, both with single-threaded BLAS: the same numbers to the last bit
    with make_engine(workers=args.workers, blas_threads=args.blas_threads) as engine:
        result = sweep(args.param, values, map=engine.map, params=params, trials=trials, method=args.method,
                       seed=args.seed, n_seeds=args.seeds)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SteerfeelError(f"--out {out}: cannot create directory ({exc.strerror or type(exc).__name__})") from None
    write_sweep_csv(result, out / "sweep.csv")
    save_figure(plot_sweep(result), out / "sweep.png")
    _out(result.table())
    _out(f"wrote {out / 'sweep.csv'} and {out / 'sweep.png'}: {len(values)} value(s) x {len(trials)} trial(s), "
         f"{result.n_unstable} not stable")
    return EXIT_OK


_SENSITIVITY_EPILOG = """\
Methods (--method):
  sobol            Sobol' S1 and ST with bootstrap intervals (Saltelli sampling, N = --n base samples,
                   a power of 2; N (D + 2) model evaluations, twice that with --second-order)
  morris           Morris screening: mu*, sigma (--n trajectories of D + 1 evaluations)
  local            normalised derivatives at the base parameters (d/d log x; d/dx * bound width for
                   k_r, t_s), central differences at two step sizes with a Richardson check
  identifiability  eigenvectors of the normalised Fisher information of the cost against --data

Outputs per trial (--outputs): rms_e [m], rms_theta_sw [rad], rms_T_a [N m] (exact stationary RMS:
trial disturbance plus driver noise), margin (1 - spectral radius), cost (against --data),
driver_mag (|theta_sw/e| of the driver alone at --omega rad/s).  Parameters are sampled
log-uniformly where the identification searches them in log coordinates, uniformly otherwise
(k_r, t_s); --range NAME=LO:HI[:log|:linear] overrides a range.  Unstable closed loops are
counted; --unstable drop (default) leaves out every Saltelli block / trajectory with an unstable
sample, clip replaces its RMS by the largest stable value.  Evaluated blocks are checkpointed in
DIR/checkpoint: after an interruption the same command with --resume continues and gives the
same indices.  DIR receives sensitivity.json, a CSV and the figure(s).

Examples:
  steerfeel sensitivity --method sobol --params c_a,k_r,q_e,W --trial 2 3 --n 256 --workers 2 --out s1
  steerfeel sensitivity --method sobol --params c_a,k_r,q_e,W --trial 2 3 --n 256 --out s1 --resume
  steerfeel sensitivity --method morris --n 30 --trial 1 --out m1
  steerfeel sensitivity --method sobol --params k_r,c_a --range k_r=0:60 --unstable clip --out kr
  steerfeel sensitivity --method local --set cocontracted --trial 1 3 --out local
  steerfeel sensitivity --method sobol --params q_e,t_s --outputs driver_mag --omega 1 5 --out mag
  steerfeel sensitivity --method identifiability --data d01_t1.csv d01_t3.csv --prewhiten --out ident
"""

_SENSITIVITY_DEFAULT_N = {"sobol": 256, "morris": 20}


def _parse_ranges(items):
    """``{name: (lo, hi)}`` and ``{name: scale}`` from --range NAME=LO:HI[:log|:linear]."""
    ranges, scales = {}, {}
    for item in items or ():
        name, sep, spec = item.partition("=")
        name = name.strip()
        parts = spec.split(":")
        try:
            if not sep or not name or len(parts) not in (2, 3):
                raise ValueError
            lo, hi = float(parts[0]), float(parts[1])
            if len(parts) == 3 and parts[2].strip() not in ("log", "linear"):
                raise ValueError
        except ValueError:
            raise ParameterError(f"--range: expected NAME=LO:HI or NAME=LO:HI:log|linear, got {item!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"--range {item}: need finite LO < HI")
        if name in ranges:
            raise ParameterError(f"--range: '{name}' is given twice")
        ranges[name] = (lo, hi)
        if len(parts) == 3:
            scales[name] = parts[2].strip()
    return ranges, scales


def _sensitivity_targets(records, prewhiten, exp):
    from identification.fit.objective import TrialTarget

    targets = []
    for rec in records:
        rec = exp.prepare(rec)
        noise_model = None
        if prewhiten:
            from identification.fit.config import profile
            from identification.fit.procedure import fit_box_jenkins

            noise_model, _ = fit_box_jenkins(rec, profile("quick"))
        targets.append(TrialTarget.from_record(rec, noise_model=noise_model, experiment=exp))
    return targets


def _cmd_sensitivity(args):
    from identification.studies import sensitivity as sens
    from identification.engine.parallel import make_engine

    from identification.report import sensitivity_plots as splots
    from steerfeel.parameters import parameter_info
    from steerfeel.plots.time_history import save_figure

    names = None
    if args.params:
        names = tuple(n.strip() for n in args.params.split(",") if n.strip())
        for n in names:
            try:
                parameter_info(n)
            except ParameterError as exc:
                raise ParameterError(f"--params: {exc}") from None
    ranges, scales = _parse_ranges(args.range)
    for n in ranges:
        try:
            parameter_info(n)
        except ParameterError as exc:
            raise ParameterError(f"--range: {exc}") from None
    from steerfeel.design import resolve_experiment
    from steerfeel.io import read_trial_data

    records = [read_trial_data(p) for p in args.data or ()]
    for path, rec in zip(args.data or (), records):
        if rec.metadata.get("trial") is None:
            raise ParameterError(f"--data {path}: the record has no trial number in its header")
    explicit = _explicit_experiment(args)
    # the experiment: --experiment, else the one the --data records carry, else niu_cole_2024
    exp = resolve_experiment(records, experiment=explicit) if records else _experiment_from_args(args)
    base = _params_from_args(argparse.Namespace(params=args.base, set=args.set, set_param=args.set_param),
                             explicit or (exp if records else None))
    trials = _numeric_trials(args.trial, exp)
    targets = _sensitivity_targets(records, args.prewhiten, exp)
    if args.method == "identifiability" and not targets:
        raise ParameterError("--method identifiability needs a data set (--data FILE ...)")
    outputs = tuple(args.outputs) if args.outputs else sens.DEFAULT_OUTPUTS + (("cost",) if targets else ())
    if args.workers > 1 and args.scheduler:
        raise ParameterError("--workers and --scheduler exclude each other (the cluster has its own workers)")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out}: exists and is not a directory")
    if args.method in ("sobol", "morris"):
        evaluator = sens.ModelOutputs(trials, outputs=outputs, base=base, targets=targets, omega=args.omega)
        sens.parameter_space(names, ranges=ranges, scales=scales, default_names=evaluator.default_names)
    elif args.method == "local":
        sens.ModelOutputs(trials, outputs=outputs, base=base, targets=targets, omega=args.omega)
    outputs_of = {"sobol": ("sensitivity.json", "indices.csv", "sobol.png"),
                  "morris": ("sensitivity.json", "indices.csv", "morris.png"),
                  "local": ("sensitivity.json", "local.csv", "local.png"),
                  "identifiability": ("sensitivity.json", "identifiability.md", "identifiability.png")}
    check_lock(out / LOCK_NAME, what=f"--out {out}")
    for name in outputs_of[args.method] if out.is_dir() else ():  # an earlier analysis is replaced only when asked
        try:
            check_output_file(out / name, overwrite=args.overwrite or args.resume, inputs=args.data or ())
        except ParameterError as exc:
            raise ParameterError(str(exc).replace("(add --overwrite to replace it)", "(add --resume to continue "
                                                  "that analysis, or --overwrite to replace it)")) from None
    bar = _Progress()
    written = []
    # a scheduler that cannot be reached fails here, before --out exists
    with make_engine(workers=args.workers, scheduler=args.scheduler, blas_threads=args.blas_threads,
                     security=_security(args)) as engine:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SteerfeelError(f"--out {out}: cannot create directory ({exc.strerror or type(exc).__name__})") \
                from None
        with output_lock(out / LOCK_NAME, what=f"--out {out}"):
            if args.resume:
                remove_temporary_files(out, what=f"--out {out}")
            if args.method in ("sobol", "morris"):
                n = args.n if args.n is not None else _SENSITIVITY_DEFAULT_N[args.method]
                run = sens.sobol_analysis if args.method == "sobol" else sens.morris_analysis
                extra = {"second_order": args.second_order} if args.method == "sobol" else {}
                result = run(evaluator, names=names, ranges=ranges, scales=scales, n=n, seed=args.seed,
                             unstable=args.unstable, engine=engine, checkpoint=out / "checkpoint", resume=args.resume,
                             progress=lambda done, total: bar(done, total, "model evaluations"), **extra)
                bar.done()
                result.write_json(out / "sensitivity.json")
                result.write_csv(out / "indices.csv")
                plot = splots.plot_sobol if args.method == "sobol" else splots.plot_morris
                save_figure(plot(result), out / f"{args.method}.png")
                written = ["sensitivity.json", "indices.csv", f"{args.method}.png"]
                _out(result.table(with_warnings=False))
            elif args.method == "local":
                result = sens.local_sensitivities(base, trials, outputs=outputs, names=names, bounds=ranges or None,
                                                  targets=targets, omega=args.omega, engine=engine)
                result.write_json(out / "sensitivity.json")
                result.write_csv(out / "local.csv")
                save_figure(splots.plot_local(result), out / "local.png")
                written = ["sensitivity.json", "local.csv", "local.png"]
                _out(result.table())
            else:
                result = sens.identifiability(targets, base, names=names, bounds=ranges or None, engine=engine)
                table = result.table_markdown()
                result.write_json(out / "sensitivity.json")
                from steerfeel.io import atomic_write_text

                atomic_write_text(out / "identifiability.md", table + "\n")
                save_figure(splots.plot_identifiability(result), out / "identifiability.png")
                written = ["sensitivity.json", "identifiability.md", "identifiability.png"]
                _out(table)
                _out(f"condition number {result.condition_number:.3g}; normalised coordinates: log x, "
                     f"or x / bound width for " + (", ".join(n for n, v in result.normalisation.items()
                                                            if v != "log") or "none"))
    _out(f"wrote {', '.join(str(out / w) for w in written)}")
    return EXIT_OK


def _error(message):
    text = " ".join(str(message).split())  # one line, whatever the message holds
    print(f"steerfeel: error: {text}", file=sys.stderr)
    return EXIT_USAGE


def main(argv=None) -> int:
    """Run the ``steerfeel`` command; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on a user error (one line on stderr), 130 on Ctrl-C.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        return _error(exc)
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_USAGE
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        with warnings.catch_warnings(record=True) as caught, blas_limits(args.blas_threads):
            from steerfeel.errors import SteerfeelWarning

            warnings.simplefilter("always", SteerfeelWarning)  # other warnings keep their filters
            try:
                return args.func(args)
            finally:
                for w in caught:
                    text = " ".join(str(w.message).split())
                    print(f"steerfeel: warning: {text}", file=sys.stderr)
    except SteerfeelError as exc:
        return _error(exc)
    except KeyboardInterrupt:
        print("steerfeel: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
