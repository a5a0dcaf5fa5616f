"""Former module path of :mod:`identification.studies.frequency` (documented in the README), kept as an alias of it."""

import sys

import identification.studies.frequency as _module

sys.modules[__name__] = _module
