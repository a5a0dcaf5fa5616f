"""What the presentation functions take: typed results, checked once at the entry.

The figures, tables and the report read the attributes of typed result
objects: :class:`identification.IdentificationResult` (``params``, ``se``,
``flags``, ``vaf``, ``per_trial``, ``snr``, ...), the
:class:`~identification.fit.snr.SNRResult` of its SNR re-identification and
the signal-noise results of :mod:`identification.studies.signal_noise`.
A results directory (or one ``result.json``) becomes typed results through
the one loader, :func:`identification.report.tables.load_results`; result
dicts (``result.json``) are converted by
:func:`identification.report.tables.as_results`.

* :func:`typed_result`, :func:`typed_results`: the entry check of the
  figure functions (a result, ``driver -> result``; no dicts);
* :func:`snr_result`, :func:`snr_error`: a result's SNR re-identification
  as an :class:`~identification.fit.snr.SNRResult`, or why it is missing;
* :func:`parameter_status`: ``identified``, ``unseen`` or ``at_bound`` from
  a result's flags.

This module does not import :class:`~identification.IdentificationResult`:
its ``plot``, ``to_frame`` and ``to_latex`` methods import the presentation
modules, which would close an import cycle.
"""

from __future__ import annotations

from collections.abc import Mapping

from identification.fit.snr import SNRResult
from steerfeel.errors import DataError, ParameterError

__all__ = ["typed_result", "typed_results", "snr_result", "snr_error", "parameter_status"]


def typed_result(result, *, what: str = "result"):
    """``result`` itself, checked to be a result object (not a ``result.json`` dict).

    Parameters
    ----------
    result : IdentificationResult
        The result.
    what : str, optional
        Its name, for the error message.

    Returns
    -------
    IdentificationResult
        ``result``.

    Raises
    ------
    ParameterError
        ``result`` is a dict or has no ``params`` (a result dict: convert
        it with :func:`identification.report.tables.as_results` or
        ``IdentificationResult.from_dict``).
    """
    if isinstance(result, Mapping) or not hasattr(result, "params"):
        raise ParameterError(
            f"{what}: expected an IdentificationResult, got {type(result).__name__} "
            "(load result.json with identification.report.tables.load_results or as_results)"
        )
    return result


def typed_results(results) -> dict:
    """``driver -> result`` with str driver ids, checked to hold result objects.

    Parameters
    ----------
    results : mapping of str to IdentificationResult
        The results, e.g. from :func:`identification.report.tables.load_results`.

    Returns
    -------
    dict of str to IdentificationResult
        In the order given (may be empty).

    Raises
    ------
    ParameterError
        ``results`` is not a mapping, or a value is not a result object
        (:func:`typed_result`).
    """
    if not isinstance(results, Mapping):
        raise ParameterError(f"results: expected a dict driver -> IdentificationResult, got {type(results).__name__}")
    return {str(d): typed_result(r, what=f"results: driver {d}") for d, r in results.items()}


def snr_error(result) -> str | None:
    """Why the SNR re-identification of a result failed (None when it did not fail or was not run).

    Parameters
    ----------
    result : IdentificationResult

    Returns
    -------
    str or None
    """
    block = result.snr
    if isinstance(block, Mapping) and block.get("error"):
        return str(block["error"])
    return None


def snr_result(result) -> SNRResult | None:
    """The SNR re-identification of a result ([1]_ section 5) as an :class:`~identification.fit.snr.SNRResult`.

    Parameters
    ----------
    result : IdentificationResult
        Its ``snr`` holds :meth:`SNRResult.to_dict` when the
        re-identification ran, ``{"error": ...}`` when it failed, ``{}``
        when it was not run.

    Returns
    -------
    SNRResult or None
        None when not run or failed (:func:`snr_error` tells which).

    Raises
    ------
    DataError
        The block is there but not readable as an SNR result.

    References
    ----------
    .. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
       parametric driver steering control model with torque feedback",
       Vehicle System Dynamics, 2024, section 5.
    """
    block = result.snr
    if isinstance(block, SNRResult):
        return block
    if not isinstance(block, Mapping) or "error" in block or block.get("snr") is None:
        return None
    try:
        return SNRResult.from_dict(block)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise DataError(
            f"driver {getattr(result, 'driver', '?')}: unreadable SNR re-identification ({type(exc).__name__}: {exc})"
        ) from None


def parameter_status(flags, name: str) -> str:
    """The status of parameter ``name`` by a result's flags, as in ``params.csv``.

    Parameters
    ----------
    flags : dict
        A result's ``flags`` (``unseen``, ``at_bound``: lists of names).
    name : str
        Parameter name.

    Returns
    -------
    str
        ``"unseen"`` (the data cannot pin it down), ``"at_bound"`` or
        ``"identified"``.
    """
    flags = flags or {}
    if name in (flags.get("unseen") or ()):
        return "unseen"
    if name in (flags.get("at_bound") or ()):
        return "at_bound"
    return "identified"
