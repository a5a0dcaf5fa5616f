"""The one fitting engine every fit in the toolkit shares.

* :mod:`identification.engine.problem`: :class:`~identification.engine.problem.Problem`,
  bounds, search transforms and a vectorised evaluate around any objective;
* :mod:`identification.engine.optimize`: the DEAP genetic algorithm, then
  SLSQP from the best individuals (:func:`~identification.engine.optimize.minimize`);
* :mod:`identification.engine.parallel`: the parallel map (serial, a local
  Dask cluster, or a remote scheduler).
"""
