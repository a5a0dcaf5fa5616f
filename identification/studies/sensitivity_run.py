"""One sensitivity analysis run end to end: checks, engine, lock, checkpoint, outputs written into a directory.

What ``steerfeel sensitivity`` does once its options are parsed:
:func:`run_sensitivity` checks the outputs against an earlier analysis in
the directory, starts the engine (local workers or a Dask scheduler),
takes the directory's lock, runs the analysis of
:mod:`identification.studies.sensitivity` (checkpointed, resumable for
Sobol' and Morris) and writes ``sensitivity.json``, a CSV or Markdown
table and the figure.  :func:`sensitivity_targets` turns trial records
into the targets of the ``cost`` output and of the identifiability
analysis.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from identification.studies import sensitivity as sens
from steerfeel.errors import ParameterError
from steerfeel.files import (
    LOCK_NAME,
    check_lock,
    check_output_file,
    make_output_directory,
    output_lock,
    remove_temporary_files,
)

__all__ = [
    "METHODS",
    "DEFAULT_N",
    "OUTPUT_FILES",
    "SensitivityRun",
    "sensitivity_targets",
    "run_sensitivity",
]

METHODS = ("sobol", "morris", "local", "identifiability")
"""tuple of str: the analyses of :func:`run_sensitivity`."""

DEFAULT_N = {"sobol": 256, "morris": 20}
"""dict: default number of Sobol' base samples and of Morris trajectories."""

OUTPUT_FILES = {
    "sobol": ("sensitivity.json", "indices.csv", "sobol.png"),
    "morris": ("sensitivity.json", "indices.csv", "morris.png"),
    "local": ("sensitivity.json", "local.csv", "local.png"),
    "identifiability": ("sensitivity.json", "identifiability.md", "identifiability.png"),
}
"""dict: the files each analysis writes into its directory."""


@dataclass(frozen=True)
class SensitivityRun:
    """What :func:`run_sensitivity` did.

    Attributes
    ----------
    method : str
        The analysis (one of :data:`METHODS`).
    result : GlobalSensitivity or LocalSensitivity or Identifiability
        Its result (:mod:`identification.studies.sensitivity`).
    files : tuple of pathlib.Path
        The files written, in the order of :data:`OUTPUT_FILES`.
    report : str
        The result as text: the table (and for identifiability the condition number and the normalisation).
    """

    method: str
    result: object
    files: tuple
    report: str


def sensitivity_targets(records, *, prewhiten=False, experiment):
    """Identification targets of trial records, for the ``cost`` output and the identifiability analysis.

    Parameters
    ----------
    records : iterable of TrialData
        Trial records (their headers name their trial).
    prewhiten : bool
        Give each target a Box-Jenkins noise model (quick profile); default no prewhitening.
    experiment : Experiment
        The experiment the records are prepared by.

    Returns
    -------
    list of TrialTarget
    """
    from identification.fit.objective import TrialTarget

    targets = []
    for rec in records:
        rec = experiment.prepare(rec)
        noise_model = None
        if prewhiten:
            from identification.fit.config import profile
            from identification.fit.procedure import fit_box_jenkins

            noise_model, _ = fit_box_jenkins(rec, profile("quick"))
        targets.append(TrialTarget.from_record(rec, noise_model=noise_model, experiment=experiment))
    return targets


def run_sensitivity(
    method,
    *,
    out_dir,
    trials,
    base,
    outputs,
    targets=(),
    names=None,
    ranges=None,
    scales=None,
    omega=None,
    n=None,
    second_order=False,
    seed=0,
    unstable="drop",
    workers=1,
    scheduler=None,
    blas_threads=1,
    security=None,
    resume=False,
    overwrite=False,
    inputs=(),
    progress=None,
    option="--out",
) -> SensitivityRun:
    """Run one sensitivity analysis and write its outputs into ``out_dir``.

    Parameters
    ----------
    method : {"sobol", "morris", "local", "identifiability"}
        The analysis.
    out_dir : str or os.PathLike
        Output directory (created; locked while the analysis runs; ``out_dir/checkpoint`` holds the evaluated
        blocks of Sobol' and Morris).
    trials : list of Trial
        Trials of the model outputs (numeric disturbance stds).
    base : DriverParams
        Base parameters (the values of everything not varied).
    outputs : tuple of str
        Model outputs (:data:`identification.studies.sensitivity.DEFAULT_OUTPUTS`, ``cost``, ``driver_mag``).
    targets : sequence of TrialTarget
        Data set of the ``cost`` output and of identifiability (:func:`sensitivity_targets`).
    names : tuple of str, optional
        Parameters varied (default the eleven identified).
    ranges : dict, optional
        ``{name: (lo, hi)}`` [SI]: ranges (Sobol', Morris) or bounds (local, identifiability).
    scales : dict, optional
        ``{name: "log" | "linear"}``: sampling scale of a range.
    omega : sequence of float, optional
        Angular frequencies of ``driver_mag`` [rad/s].
    n : int, optional
        Sobol' base samples or Morris trajectories (default :data:`DEFAULT_N`).
    second_order : bool
        Sobol': also second-order indices.
    seed : int
        The one seed.
    unstable : {"drop", "clip"}
        Treatment of unstable samples.
    workers : int
        Local worker processes.
    scheduler : str, optional
        Dask scheduler address instead of local workers.
    blas_threads : int
        BLAS threads of every worker.
    security : optional
        TLS settings of a ``tls://`` scheduler.
    resume : bool
        Continue an interrupted analysis in ``out_dir``.
    overwrite : bool
        Replace the outputs of an earlier analysis in ``out_dir``.
    inputs : iterable of path
        Files the analysis reads (never replaced).
    progress : callable, optional
        ``progress(done, total)`` of the model evaluations (Sobol', Morris).
    option : str
        Name of ``out_dir`` in messages.

    Returns
    -------
    SensitivityRun

    Raises
    ------
    ParameterError
        ``out_dir`` is a file, an output exists (without ``resume`` or ``overwrite``), or a setting is invalid.
    SteerfeelError
        ``out_dir`` cannot be created or is locked by a running analysis.
    """
    from identification.engine.parallel import make_engine

    if method not in METHODS:
        raise ParameterError(f"unknown sensitivity method {method!r} (known: {', '.join(METHODS)})")
    ranges = {} if ranges is None else ranges
    scales = {} if scales is None else scales
    out = Path(out_dir)
    evaluator = None
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{option} {out}: exists and is not a directory")
    if method in ("sobol", "morris"):
        evaluator = sens.ModelOutputs(trials, outputs=outputs, base=base, targets=targets, omega=omega)
        sens.parameter_space(names, ranges=ranges, scales=scales, default_names=evaluator.default_names)
    elif method == "local":
        sens.ModelOutputs(trials, outputs=outputs, base=base, targets=targets, omega=omega)
    check_lock(out / LOCK_NAME, what=f"{option} {out}")
    for name in OUTPUT_FILES[method] if out.is_dir() else ():  # an earlier analysis is replaced only when asked
        try:
            check_output_file(out / name, overwrite=overwrite or resume, inputs=inputs, option=option)
        except ParameterError as exc:
            raise ParameterError(
                str(exc).replace(
                    "(add --overwrite to replace it)",
                    "(add --resume to continue that analysis, or --overwrite to replace it)",
                )
            ) from None
    # a scheduler that cannot be reached fails here, before out_dir exists
    with make_engine(workers=workers, scheduler=scheduler, blas_threads=blas_threads, security=security) as engine:
        make_output_directory(out, option=option)
        with output_lock(out / LOCK_NAME, what=f"{option} {out}"):
            if resume:
                remove_temporary_files(out, what=f"{option} {out}")
            result, report = _run(
                method,
                out,
                engine=engine,
                evaluator=evaluator,
                trials=trials,
                base=base,
                outputs=outputs,
                targets=targets,
                names=names,
                ranges=ranges,
                scales=scales,
                omega=omega,
                n=n,
                second_order=second_order,
                seed=seed,
                unstable=unstable,
                resume=resume,
                progress=progress,
            )
    return SensitivityRun(
        method=method, result=result, files=tuple(out / name for name in OUTPUT_FILES[method]), report=report
    )


def _run(
    method,
    out,
    *,
    engine,
    evaluator,
    trials,
    base,
    outputs,
    targets,
    names,
    ranges,
    scales,
    omega,
    n,
    second_order,
    seed,
    unstable,
    resume,
    progress,
):
    """Run the analysis in the locked directory, write its files; return (result, report text)."""
    from identification.report import sensitivity_plots as splots
    from steerfeel.files import atomic_write_text
    from steerfeel.plots.time_history import save_figure

    files = OUTPUT_FILES[method]
    if method in ("sobol", "morris"):
        n = n if n is not None else DEFAULT_N[method]
        analysis = sens.sobol_analysis if method == "sobol" else sens.morris_analysis
        extra = {"second_order": second_order} if method == "sobol" else {}
        result = analysis(
            evaluator,
            names=names,
            ranges=ranges,
            scales=scales,
            n=n,
            seed=seed,
            unstable=unstable,
            engine=engine,
            checkpoint=out / "checkpoint",
            resume=resume,
            progress=progress,
            **extra,
        )
        result.write_json(out / files[0])
        result.write_csv(out / files[1])
        plot = splots.plot_sobol if method == "sobol" else splots.plot_morris
        save_figure(plot(result), out / files[2])
        return result, result.table(with_warnings=False)
    if method == "local":
        result = sens.local_sensitivities(
            base,
            trials,
            outputs=outputs,
            names=names,
            bounds=ranges or None,
            targets=targets,
            omega=omega,
            engine=engine,
        )
        result.write_json(out / files[0])
        result.write_csv(out / files[1])
        save_figure(splots.plot_local(result), out / files[2])
        return result, result.table()
    result = sens.identifiability(targets, base, names=names, bounds=ranges or None, engine=engine)
    table = result.table_markdown()
    result.write_json(out / files[0])
    atomic_write_text(out / files[1], table + "\n")
    save_figure(splots.plot_identifiability(result), out / files[2])
    normalised = ", ".join(name for name, v in result.normalisation.items() if v != "log") or "none"
    return result, (
        f"{table}\ncondition number {result.condition_number:.3g}; normalised coordinates: log x, "
        f"or x / bound width for {normalised}"
    )
