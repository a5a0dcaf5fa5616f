"""The ``steerfeel`` command line: a thin layer over the Python API.

Commands: ``simulate``, ``cohort``, ``plot``, ``params``, ``fit``, ``table``, ``report``,
``sensitivity``, ``sweep``, ``lanechange``, ``experiment``, ``demo`` (run
``steerfeel COMMAND --help`` for options and examples).  Results go to
stdout, progress and diagnostics to stderr.  Every user error (a
:class:`~steerfeel.errors.SteerfeelError`, or misuse of the options) is
reported as one line ``steerfeel: error: <message>`` on stderr with exit
status 2, no traceback and no partial output file.

One module per command (:mod:`steerfeel.cli.simulate`, ...), each with
``add_parser(subparsers)`` and ``run(args) -> int``; what they share is in
:mod:`steerfeel.cli.common`, the progress display of the long commands
(elapsed time, estimate of what is left, ``--quiet``) in
:mod:`steerfeel.cli.progress`; :mod:`steerfeel.cli.app` builds the parser and
runs a command.  The command modules import the ``identification`` package
and matplotlib only when they run.
"""

from steerfeel.cli.app import build_parser, main

__all__ = ["main", "build_parser"]
