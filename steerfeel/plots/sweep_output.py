"""The output directory of a parameter sweep: ``sweep.csv`` and ``sweep.png``, each written atomically.

:func:`check_sweep_output` refuses a directory whose files would be
replaced without ``overwrite`` (call it before the sweep, so a refused run
costs nothing); :func:`write_sweep_output` creates the directory and writes
the CSV (:func:`steerfeel.plots.sweep.write_sweep_csv`, through
:mod:`steerfeel.files`) and the figure (:func:`steerfeel.plots.sweep.plot_sweep`,
saved with :func:`steerfeel.plots.time_history.save_figure`).
"""

from __future__ import annotations

from pathlib import Path

from steerfeel.errors import ParameterError
from steerfeel.files import check_output_file, make_output_directory
from steerfeel.plots.sweep import plot_sweep, write_sweep_csv
from steerfeel.plots.time_history import save_figure

__all__ = ["SWEEP_CSV", "SWEEP_FIGURE", "check_sweep_output", "write_sweep_output"]

SWEEP_CSV = "sweep.csv"
"""str: name of a sweep's CSV file in its output directory."""
SWEEP_FIGURE = "sweep.png"
"""str: name of a sweep's figure in its output directory."""


def check_sweep_output(directory, *, overwrite: bool = False, option: str = "--out") -> None:
    """Refuse an output directory a sweep cannot write into.

    Parameters
    ----------
    directory : str or os.PathLike
        The output directory (it need not exist yet).
    overwrite : bool
        Allow replacing the ``sweep.csv`` and ``sweep.png`` of an earlier sweep.
    option : str
        The option that names ``directory``, for the message.

    Raises
    ------
    ParameterError
        ``directory`` exists and is not a directory, or a file of the sweep
        exists there without ``overwrite`` (one line naming it).
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ParameterError(f"{option} {directory}: exists and is not a directory")
    if directory.is_dir():
        for name in (SWEEP_CSV, SWEEP_FIGURE):
            check_output_file(directory / name, overwrite=overwrite)


def write_sweep_output(result, directory, *, option: str = "--out") -> tuple:
    """Write a sweep's CSV file and figure into a directory (created if needed).

    Parameters
    ----------
    result : steerfeel.sweep.SweepResult
        The sweep.
    directory : str or os.PathLike
        The output directory.
    option : str
        The option that names ``directory``, for messages.

    Returns
    -------
    tuple of pathlib.Path
        The files written: ``(directory / "sweep.csv", directory / "sweep.png")``.

    Raises
    ------
    SteerfeelError
        The directory cannot be created or a file cannot be written (one
        line naming it; no partial file is left).
    """
    directory = Path(directory)
    make_output_directory(directory, option=option)
    csv_path, figure_path = directory / SWEEP_CSV, directory / SWEEP_FIGURE
    write_sweep_csv(result, csv_path)
    save_figure(plot_sweep(result), figure_path)
    return csv_path, figure_path
