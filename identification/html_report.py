"""Former module path of :mod:`identification.report.html` (documented in the README), kept as an alias of it."""

import sys

import identification.report.html as _module

sys.modules[__name__] = _module
