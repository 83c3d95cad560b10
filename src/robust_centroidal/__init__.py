"""robust_centroidal: robust centroidal momentum trajectories for legged robots.

Nominal and stochastic sequential convex programming (SCP) of the centroidal dynamics, whole-body
DDP with Crocoddyl, PyBullet Monte Carlo trials, and the reports that compare them.

The public API (:mod:`robust_centroidal.api`), re-exported here::

    import robust_centroidal as rc

    plan = rc.plan("solo12_trot", mode="stochastic")
    trial = rc.simulate(plan, scenario="flat", seed=1)
    print(trial.metrics["slippage"])

The result types are imported on first use (``rc.MotionPlan``, ``rc.TrialResult``, ...), so that
``import robust_centroidal`` loads no solver or simulator.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from .api import (
    check,
    derive_config,
    load_plan,
    plan,
    planner_config,
    report,
    run_campaign,
    save_plan,
    simulate,
)
from .errors import (
    ConfigError,
    MissingExtraError,
    PlanFileError,
    RobotError,
    RobustCentroidalError,
    SimulationError,
)

try:
    __version__ = version("robust-centroidal")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

#: Types re-exported on first use: name -> (module, name there).
_LAZY = {
    "MotionPlan": ("robust_centroidal.plans.motion", "MotionPlan"),
    "PlannerConfig": ("robust_centroidal.config.planner", "PlannerConfig"),
    "ScenarioConfig": ("robust_centroidal.config.scenario", "ScenarioConfig"),
    "TrialResult": ("robust_centroidal.sim.rollout", "TrialResult"),
    "CalibrationResult": ("robust_centroidal.stochastic.calibration", "Calibration"),
    "CampaignSpec": ("robust_centroidal.campaign.spec", "CampaignSpec"),
    "CampaignSummary": ("robust_centroidal.campaign.runner", "CampaignSummary"),
    "CampaignError": ("robust_centroidal.campaign.spec", "CampaignError"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module, attr = _LAZY[name]
        return getattr(import_module(module), attr)
    raise AttributeError(f"module 'robust_centroidal' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "ConfigError",
    "MissingExtraError",
    "PlanFileError",
    "RobotError",
    "RobustCentroidalError",
    "SimulationError",
    "__version__",
    "check",
    "derive_config",
    "load_plan",
    "plan",
    "planner_config",
    "report",
    "run_campaign",
    "save_plan",
    "simulate",
    *_LAZY,
]
