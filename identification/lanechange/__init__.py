"""The lane-change strand's identification: direct and indirect fits of McRuer and Donges models, and the studies.

* :mod:`~identification.lanechange.fit`: preparing records, direct and
  indirect identification with a delay scan, 2-fold cross-validation;
* :mod:`~identification.lanechange.study`: the studies of papers 000 and 001.
"""

from identification.lanechange import fit
from identification.lanechange.fit import (  # noqa: F401 (the names of __all__, taken from fit below)
    METHODS,
    CrossValidation,
    LaneChangeConfig,
    LaneChangeData,
    LaneChangeFit,
    cross_validate,
    evaluate,
    fit_lanechange,
    prepare,
)

# the public names of ``fit`` but its studies' helper ``simulate_segment``
__all__ = [name for name in fit.__all__ if name != "simulate_segment"]
