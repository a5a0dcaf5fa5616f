"""The lane-change strand: plant, wind, forcing, driver models and their simulation.

Papers 000 ("A Simple State-Space Model of Human Driver Applicable to Windy
Conditions") and 001 ("Comparison of Direct and Indirect Identification of a
Human Driver Model").  Identification lives in :mod:`identification.lanechange.fit`.
"""

from steerfeel.lanechange.forcing import LaneSequence, lane_sequence, trim_start
from steerfeel.lanechange.models import MODELS, DriverPolynomials, LaneChangeModel, get_model
from steerfeel.lanechange.plant import D_S, K_S, LaneChangePlant, U
from steerfeel.lanechange.simulation import (
    LoopStability,
    closed_loop,
    closed_loop_polynomials,
    loop_stability,
    open_loop,
)
from steerfeel.lanechange.virtual import (
    FAMILIES,
    VirtualCohort,
    VirtualDriver,
    draw_virtual_drivers,
    lanechange_cohort,
    simulate_lanechange,
    write_lanechange_cohort,
)
from steerfeel.lanechange.wind import SCENARIOS, WindScenario, wind_disturbance, wind_filter

__all__ = [
    "MODELS",
    "LaneChangeModel",
    "DriverPolynomials",
    "get_model",
    "D_S",
    "K_S",
    "U",
    "LaneChangePlant",
    "LoopStability",
    "closed_loop",
    "closed_loop_polynomials",
    "loop_stability",
    "open_loop",
    "LaneSequence",
    "lane_sequence",
    "trim_start",
    "FAMILIES",
    "VirtualCohort",
    "VirtualDriver",
    "draw_virtual_drivers",
    "lanechange_cohort",
    "simulate_lanechange",
    "write_lanechange_cohort",
    "SCENARIOS",
    "WindScenario",
    "wind_disturbance",
    "wind_filter",
]
