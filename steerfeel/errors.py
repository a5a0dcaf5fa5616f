"""Exceptions of steerfeel.

Every error a user can cause by bad input is a :class:`SteerfeelError`; its
message is a single line that names the file, column, row or option at fault.
The command-line interface prints that line and exits with status 2.
"""

__all__ = ["SteerfeelError", "DataError", "ParameterError", "UnstableClosedLoop", "SteerfeelWarning", "CleanupWarning"]


class SteerfeelError(Exception):
    """Base class of all user-facing steerfeel errors (one-line message)."""


class DataError(SteerfeelError, ValueError):
    """A data file is malformed: missing column, NaN, bad sampling, too short."""


class ParameterError(SteerfeelError, ValueError):
    """A parameter or option value is invalid (unknown name, out of range)."""


class UnstableClosedLoop(SteerfeelError):
    """The closed driver-steering-vehicle loop is unstable.

    This is a legal, reportable outcome (e.g. a destabilising stretch-reflex
    gain), raised only where a finite response is required, such as
    :meth:`steerfeel.DriverModel.predict`.  ``spectral_radius`` holds the
    largest closed-loop pole magnitude.
    """

    def __init__(self, message, spectral_radius=float("nan")):
        super().__init__(message)
        self.spectral_radius = spectral_radius


class SteerfeelWarning(UserWarning):
    """Base class of steerfeel's warnings; the command line prints each as one ``steerfeel: warning:`` line."""


class CleanupWarning(SteerfeelWarning):
    """Leftovers of an interrupted run (a stale lock, temporary files or directories) were removed."""
