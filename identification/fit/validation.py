"""Validation of an identified parameter set: VAF and model efficiency per trial and window.

:func:`validation_table` simulates the driver model of a parameter set on
each record's inputs and compares its handwheel angle with the measured one
on the identification and validation windows (VAF, eq. 4 of Niu & Cole
2024, and model efficiency, :mod:`identification.metrics`), beside the
Box-Jenkins VAF, the upper bound.  Used by the four-step procedure
(:mod:`identification.fit.procedure`) and the SNR re-identification
(:mod:`identification.fit.snr`).
"""

from __future__ import annotations

import numpy as np

import steerfeel as sf
from identification import metrics
from identification.fit.objective import identification_window, record_inputs, trial_for_record

__all__ = ["validation_table"]


def validation_table(params, records, bj_summaries=None) -> dict:
    """VAF [%] and ME [-] per trial on the identification and validation windows.

    Parameters
    ----------
    params : steerfeel.DriverParams
        The parameter set.
    records : dict of int to steerfeel.TrialData
        The prepared records, by trial number (with their ``windows``).
    bj_summaries : dict of int to dict, optional
        Per trial, the Box-Jenkins summary (its ``vaf_identification`` and
        ``vaf_validation`` [%] are copied).

    Returns
    -------
    dict
        ``{trial: {"vaf_identification", "me_identification",
        "vaf_validation", "me_validation", "bj_vaf_identification",
        "bj_vaf_validation"}}`` (the windows the record declares); ``None``
        values for an unstable loop.
    """
    out = {}
    for n, rec in sorted(records.items()):
        row = {}
        trial = trial_for_record(rec)
        model = sf.DriverModel(params, trial)
        sim = model.response(record_inputs(rec, trial), outputs=("theta_sw",))["theta_sw"] if model.is_stable else None
        for win in ("identification", "validation"):
            if win not in (rec.metadata.get("windows") or {}):
                continue
            k0, k1 = identification_window(rec, win)
            y = np.asarray(rec.theta_sw[k0:k1], float)
            row[f"vaf_{win}"] = None if sim is None else metrics.vaf(y, sim[k0:k1])
            row[f"me_{win}"] = None if sim is None else metrics.model_efficiency(y, sim[k0:k1])
            if bj_summaries and n in bj_summaries:
                row[f"bj_vaf_{win}"] = bj_summaries[n].get(f"vaf_{win}")
        out[n] = row
    return out
