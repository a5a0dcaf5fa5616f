"""Studies of fitted models: sensitivity, signal-dependent noise, frequency-domain views.

* :mod:`~identification.studies.sensitivity`: Sobol, Morris, local
  derivatives, identifiability;
* :mod:`~identification.studies.signal_noise`: activation-torque estimates and
  the noise-against-signal analysis of the paper's Figure 8;
* :mod:`~identification.studies.frequency`: frequency responses of a fit with
  uncertainty bands and the Box-Jenkins responses.
"""
