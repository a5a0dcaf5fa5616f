"""The driver-model contract shared by the LQG strand and the lane-change strand.

A driver model is anything built from ``(params, trial)`` that offers

* ``input_names`` : tuple of str, the signals it is driven by;
* ``output_names`` : tuple of str, the signals it can return;
* ``is_stable`` : bool, whether its response is bounded (a model that is
  not stable cannot be predicted from);
* ``predict(**inputs, outputs=...)`` : dict of str to ndarray, the named
  output histories (from rest) for named input histories, one value per
  sample, in physical units.

:class:`DriverModelProtocol` states it (``runtime_checkable``, so
``isinstance`` checks the names), and :data:`DRIVER_MODELS` maps a model's
name to its builder.  A new driver model is one module that defines a
builder and calls :func:`register_driver_model` once; generic code (the
prediction-error objective of :mod:`identification.fit.objective`, the
optimisers of :mod:`identification.engine`) builds it by name with
:func:`build_driver_model` and never names its class.

Registered here by their modules: ``"lqg"`` (:class:`steerfeel.DriverModel`,
the closed loop of Niu & Cole, built from ``(DriverParams, Trial)``) and
``"mcruer"``, ``"mcruer1"``, ``"donges"``
(:class:`steerfeel.lanechange.simulation.LaneChangeDriver`, the lane-change
driver filters, built from ``(dict of coefficients plus "delay", Ts)``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

from steerfeel.errors import ParameterError

__all__ = ["DriverModelProtocol", "DRIVER_MODELS", "register_driver_model", "build_driver_model"]


@runtime_checkable
class DriverModelProtocol(Protocol):
    """What every driver model offers (see the module docstring).

    Attributes
    ----------
    input_names : tuple of str
        Names accepted by :meth:`predict` as keyword arguments.
    output_names : tuple of str
        Names :meth:`predict` can return.
    is_stable : bool
        Whether the model's response is bounded.
    """

    input_names: tuple
    output_names: tuple
    is_stable: bool

    def predict(self, **inputs) -> dict:
        """Output histories (from rest) for named input histories; ``outputs=`` selects them."""
        ...


DRIVER_MODELS: dict = {}
"""dict of str to callable: model name -> builder ``builder(params, trial) -> DriverModelProtocol``."""


def register_driver_model(name: str, builder: Callable) -> Callable:
    """Register a driver-model builder under a name.

    Parameters
    ----------
    name : str
        The model's name (what :func:`build_driver_model` and the generic
        objectives take).
    builder : callable
        ``builder(params, trial)`` returning an object that satisfies
        :class:`DriverModelProtocol`; a class whose ``__init__`` takes
        ``(params, trial)`` will do.

    Returns
    -------
    callable
        ``builder`` (so the call can decorate a function).

    Raises
    ------
    ParameterError
        If ``name`` is not a non-empty string, ``builder`` is not callable,
        or another builder is already registered under ``name``.
    """
    if not isinstance(name, str) or not name:
        raise ParameterError(f"driver model name must be a non-empty string, got {name!r}")
    if not callable(builder):
        raise ParameterError(f"driver model '{name}': builder must be callable, got {builder!r}")
    if DRIVER_MODELS.get(name, builder) is not builder:
        raise ParameterError(f"driver model '{name}' is already registered ({DRIVER_MODELS[name]!r})")
    DRIVER_MODELS[name] = builder
    return builder


def build_driver_model(name: str, params, trial):
    """Build the registered driver model ``name`` for ``(params, trial)``.

    Parameters
    ----------
    name : str
        A key of :data:`DRIVER_MODELS`.
    params
        The model's parameters (its builder documents their type).
    trial
        The conditions it runs in (its builder documents their type).

    Returns
    -------
    DriverModelProtocol

    Raises
    ------
    ParameterError
        For an unknown name.
    """
    try:
        builder = DRIVER_MODELS[name]
    except (KeyError, TypeError):
        raise ParameterError(f"unknown driver model {name!r} (registered: {', '.join(DRIVER_MODELS)})") from None
    return builder(params, trial)
