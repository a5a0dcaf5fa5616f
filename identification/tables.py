"""Former module path of :mod:`identification.report.tables` (documented in the README), kept as an alias of it."""

import sys

import identification.report.tables as _module

sys.modules[__name__] = _module
