"""The lane-change strand's identification: direct and indirect fits of McRuer and Donges models, and the studies.

* :mod:`~identification.lanechange.fit`: preparing records, direct and
  indirect identification with a delay scan, 2-fold cross-validation;
* :mod:`~identification.lanechange.study`: the studies of papers 000 and 001.
"""

from identification.lanechange.fit import (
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

__all__ = ["LaneChangeConfig", "LaneChangeData", "LaneChangeFit", "CrossValidation", "METHODS",
           "prepare", "fit_lanechange", "evaluate", "cross_validate"]
