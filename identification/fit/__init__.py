"""The LQG driver's fit: data, the prediction-error criterion, the four-step procedure, SNR, uncertainty, cohorts.

* :mod:`~identification.fit.config`: every setting and the named profiles;
* :mod:`~identification.fit.data`: reading records and cohorts for a fit;
* :mod:`~identification.fit.objective`: the weighted, prewhitened prediction
  error of the paper's eq. 3;
* :mod:`~identification.fit.noise`: the W noise scaling;
* :mod:`~identification.fit.procedure`: :func:`~identification.fit.procedure.identify`,
  the four steps, per-trial sets, the result;
* :mod:`~identification.fit.snr`: the SNR re-identification;
* :mod:`~identification.fit.uncertainty`: standard errors, Cramér–Rao bounds,
  profile intervals;
* :mod:`~identification.fit.runner`: a cohort of drivers, resumable;
* :mod:`~identification.fit.plan`: the stages a fit reports and their
  expected costs (for progress displays).
"""
