"""The non-parametric bound: the Box-Jenkins estimator of each trial (:mod:`identification.estimator.boxjenkins`)."""
