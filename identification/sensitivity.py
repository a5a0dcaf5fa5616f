"""Former module path of :mod:`identification.studies.sensitivity` (in the README), kept as an alias of it."""

import sys

import identification.studies.sensitivity as _module

sys.modules[__name__] = _module
