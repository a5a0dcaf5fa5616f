"""Plots of model quantities: the one room of the model package that imports matplotlib.

* :mod:`steerfeel.plots.time_history`: time histories of trial records
  (Figure 11's layout) and :func:`~steerfeel.plots.time_history.save_figure`;
* :mod:`steerfeel.plots.frequency`: frequency responses and their bands;
* :mod:`steerfeel.plots.sweep`: RMS metrics against a swept parameter;
* :mod:`steerfeel.plots.lanechange`: the lane-change strand's ME bars,
  parameters and validation.

Nothing here is imported by ``import steerfeel``: import the module you
need (matplotlib is loaded then).  The figures of a fit are in
:mod:`identification.report`.
"""
