"""identification: fitting steerfeel driver models to measured trials.

Uses ``steerfeel`` only through its public API.  One engine serves every
fit in the toolkit: :class:`Problem` (bounds and search transforms),
:func:`minimize` (DEAP genetic algorithm, then SLSQP from the best
individuals), the parallel map of :mod:`identification.engine.parallel` (serial, a
local Dask cluster, or a remote scheduler), the metrics of
:mod:`identification.metrics`; the LQG-specific parts are the weighted
prediction error (:mod:`identification.fit.objective`), the W noise scaling
(:mod:`identification.fit.noise`) and the uncertainty analysis
(:mod:`identification.fit.uncertainty`).
"""

from identification.engine.optimize import FitResult, GAResult, OptimizerConfig, minimize, refine_sqp, run_ga
from identification.engine.parallel import DaskEngine, Engine, SerialEngine, make_engine
from identification.engine.problem import DEFAULT_PENALTY, TRANSFORMS, Problem
from identification.estimator.boxjenkins import BoxJenkinsResult, WhitenessTest, box_jenkins, whiteness_test
from identification.fit.config import PROFILES, FitConfig, load_config, profile
from identification.fit.procedure import IdentificationResult, identify
from identification.fit.runner import fit_cohort
from identification.fit.snr import SNRPredictionError, SNRResult, identify_snr, snr_bounds, snr_fixed_point, snr_limits
from identification.fit.uncertainty import Polish, ProfileInterval, criterion_thresholds, polish, profile_interval
from identification.metrics import model_efficiency, vaf
from identification.studies.frequency import (
    ParameterCovariance,
    band_from_covariance,
    box_jenkins_response,
    frequency_views,
    parameter_covariance,
    response_band,
)
from identification.studies.signal_noise import (
    estimate_activation_torque,
    fit_origin_line,
    measurement_noise_vs_signal,
    rms_activation_torque,
    signal_dependent_noise,
)

__all__ = [
    "estimate_activation_torque",
    "fit_origin_line",
    "measurement_noise_vs_signal",
    "rms_activation_torque",
    "signal_dependent_noise",
    "BoxJenkinsResult",
    "WhitenessTest",
    "box_jenkins",
    "whiteness_test",
    "FitConfig",
    "IdentificationResult",
    "PROFILES",
    "SNRPredictionError",
    "SNRResult",
    "fit_cohort",
    "identify",
    "identify_snr",
    "load_config",
    "profile",
    "Polish",
    "polish",
    "criterion_thresholds",
    "ProfileInterval",
    "profile_interval",
    "snr_bounds",
    "snr_fixed_point",
    "snr_limits",
    "DEFAULT_PENALTY",
    "DaskEngine",
    "Engine",
    "FitResult",
    "GAResult",
    "OptimizerConfig",
    "Problem",
    "ParameterCovariance",
    "band_from_covariance",
    "box_jenkins_response",
    "frequency_views",
    "parameter_covariance",
    "response_band",
    "SerialEngine",
    "TRANSFORMS",
    "make_engine",
    "minimize",
    "model_efficiency",
    "refine_sqp",
    "run_ga",
    "vaf",
]
