"""Made-up identification results for the presentation tests (no fit): one builder shared by the test files.

``made_up_result`` builds an :class:`~identification.fit.procedure.IdentificationResult`
whose numbers follow simple rules, so that a test can state what a figure,
table or page must show: standard errors ``se_fraction`` of each value plus
``se_floor`` (NaN for ``nan_se``), the identification-window VAF of trial
``n`` ``80 - n - vaf_identification_drop``, the validation VAF ``78 - n -
vaf_validation_drop``, the Box-Jenkins bounds ``90 - n`` and ``88 - n``,
per-trial VAFs ``85 - n`` and ``82 - n``.
"""

import steerfeel as sf
from identification.fit.procedure import IdentificationResult

TRIALS = (1, 2, 3)


def made_up_result(
    driver,
    *,
    params,
    se_fraction=0.05,
    se_floor=0.0,
    nan_se=("W",),
    vaf_identification_drop=0.0,
    vaf_validation_drop=0.0,
    per_trial=True,
    per_trial_params=None,
    per_trial_unseen=(),
    unseen=(),
    at_bound=(),
    box_jenkins=None,
    seed=None,
    snr=None,
    trials=TRIALS,
):
    """An IdentificationResult with made-up numbers (rules in the module notes).

    ``per_trial_params(n)`` gives trial ``n``'s own set (default ``params``);
    ``seed`` and ``snr`` are set only when given; ``trials`` are the trial
    numbers (default 1, 2, 3).
    """
    se = {n: se_fraction * abs(getattr(params, n)) + se_floor for n in sf.IDENTIFIED}
    for n in nan_se:
        se[n] = float("nan")
    vaf = {
        n: {
            "vaf_identification": 80.0 - n - vaf_identification_drop,
            "me_identification": 0.8,
            "vaf_validation": 78.0 - n - vaf_validation_drop,
            "me_validation": 0.78,
            "bj_vaf_identification": 90.0 - n,
            "bj_vaf_validation": 88.0 - n,
        }
        for n in trials
    }
    pt = {}
    if per_trial:
        pt = {
            n: {
                "params": params if per_trial_params is None else per_trial_params(n),
                "se": dict(se),
                "crb": {},
                "flags": {"unseen": list(per_trial_unseen), "fixed": [], "at_bound": []},
                "vaf": {"vaf_identification": 85.0 - n, "vaf_validation": 82.0 - n},
            }
            for n in trials
        }
    extra = {}
    if seed is not None:
        extra["seed"] = seed
    if snr is not None:
        extra["snr"] = snr
    return IdentificationResult(
        driver=driver,
        params=params,
        se=se,
        crb=dict(se),
        flags={"unseen": list(unseen), "at_bound": list(at_bound), "W_scaling": "scaled"},
        correlation={"names": [], "matrix": []},
        vaf=vaf,
        box_jenkins={} if box_jenkins is None else box_jenkins,
        steps=[],
        per_trial=pt,
        **extra,
    )
