"""steerfeel: neuromuscular LQG driver steering models with steering torque feedback.

The forward model of Niu & Cole (Vehicle System Dynamics, 2024): a Hill
muscle, arm and handwheel inertia, torsion bar, steering column and
single-track vehicle, controlled by an LQG driver (LQR + Kalman filter with
efference copy) with a stretch reflex and sensory delays.  SI units, angles
in rad, throughout.
"""

from steerfeel import cohort, contract  # noqa: F401  (sf.cohort, sf.contract: modules users reach as attributes)
from steerfeel.design import (
    DEFAULT_EXPERIMENT,
    EXPERIMENTS,
    Experiment,
    ExperimentError,
    check_params_apparatus,
    experiment,
    experiment_from_header,
    read_record,
    record_experiment,
    resolve_experiment,
)
from steerfeel.driver import CLOSED_LOOP_INPUTS, CLOSED_LOOP_OUTPUTS, DriverModel, OutputCovariance
from steerfeel.errors import DataError, ParameterError, SteerfeelError, UnstableClosedLoop
from steerfeel.files import atomic_directory
from steerfeel.frequency import (
    FrequencyBand,
    FrequencyResponse,
    LoopMargins,
    closed_loop_response,
    driver_response,
    loop_transfer,
    open_visual_loop,
    path_loop_margins,
)
from steerfeel.io import TrialData, read_trial_data, write_trial_data
from steerfeel.logs import LogFormat
from steerfeel.manifest import Manifest, ManifestEntry, read_manifest
from steerfeel.parameters import (
    FIXED,
    IDENTIFIED,
    PARAMETER_SETS,
    DriverParams,
    default_bounds,
    load_params,
    parameter_info,
    save_params,
)
from steerfeel.plant import discrete_plant, internal_model, plant
from steerfeel.riccati import RiccatiError, solve_dare
from steerfeel.signals import SIGNAL_UNITS, SIGNALS
from steerfeel.simulation import simulate
from steerfeel.trials import DISTURBANCE_INPUTS, RECORD_STD, TRIALS, Disturbance, Trial, trial

__version__ = "0.1.0"

__all__ = [
    "CLOSED_LOOP_INPUTS",
    "CLOSED_LOOP_OUTPUTS",
    "DataError",
    "Disturbance",
    "DriverModel",
    "DriverParams",
    "FIXED",
    "IDENTIFIED",
    "OutputCovariance",
    "PARAMETER_SETS",
    "ParameterError",
    "SIGNALS",
    "SIGNAL_UNITS",
    "SteerfeelError",
    "TRIALS",
    "Trial",
    "UnstableClosedLoop",
    "default_bounds",
    "discrete_plant",
    "internal_model",
    "load_params",
    "parameter_info",
    "plant",
    "save_params",
    "trial",
    "TrialData",
    "read_trial_data",
    "write_trial_data",
    "simulate",
    "RiccatiError",
    "solve_dare",
    "FrequencyBand",
    "FrequencyResponse",
    "LoopMargins",
    "closed_loop_response",
    "driver_response",
    "loop_transfer",
    "open_visual_loop",
    "path_loop_margins",
    "atomic_directory",
    "DISTURBANCE_INPUTS",
    "RECORD_STD",
    "DEFAULT_EXPERIMENT",
    "EXPERIMENTS",
    "Experiment",
    "ExperimentError",
    "LogFormat",
    "Manifest",
    "ManifestEntry",
    "read_manifest",
    "check_params_apparatus",
    "experiment",
    "experiment_from_header",
    "read_record",
    "record_experiment",
    "resolve_experiment",
]
