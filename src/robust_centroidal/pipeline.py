"""Planning pipeline (paper Fig. 1) as plain function composition on in-memory objects:

robot, gait -> ContactPlan -> [whole-body DDP warm start] -> SCP (nominal | stochastic)
            -> [whole-body DDP tracking] -> MotionPlan
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .config import PlannerConfig
from .contact.gaits import make_contact_plan
from .errors import ConfigError
from .plan import MotionPlan
from .problem import CentroidalOCP, Trajectory, build_ocp, simple_guess
from .robot import load_robot
from .scp import ScpResult, result_summary, solve_scp

log = logging.getLogger(__name__)

MODES = ("nominal", "stochastic")


@dataclass
class PlanningOutcome:
    """Everything a planning run produced: the plan plus the solver results behind it."""

    plan: MotionPlan
    scp: ScpResult
    ocp: CentroidalOCP
    stages: dict[str, Any] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        ok = self.scp.converged
        for stage in self.stages.values():
            ok = ok and getattr(stage, "converged", True)
        return ok


def solve_centroidal(
    config: PlannerConfig,
    mode: str,
    ocp: CentroidalOCP,
    guess: Trajectory | None = None,
    callback: Callable[..., None] | None = None,
) -> ScpResult:
    """Run the nominal or stochastic SCP on ``ocp``."""
    if mode == "nominal":
        return solve_scp(ocp, guess, config.scp, callback=callback)
    if mode == "stochastic":
        from .stochastic import solve_stochastic

        return solve_stochastic(ocp, guess, config, callback=callback)
    raise ConfigError(f"mode must be one of {list(MODES)}, got {mode!r}")


def plan_motion(
    config: PlannerConfig,
    mode: str = "nominal",
    whole_body: bool = False,
    callback: Callable[..., None] | None = None,
) -> PlanningOutcome:
    """Plan a motion for ``config`` (robot, gait, weights) with the chosen SCP mode."""
    if mode not in MODES:
        raise ConfigError(f"mode must be one of {list(MODES)}, got {mode!r}")
    robot = load_robot(config.robot)
    contacts = make_contact_plan(config.gait, robot.feet0, robot.feet)
    stages: dict[str, Any] = {}
    stochastic_model = None
    if mode == "stochastic":
        from .stochastic import stochastic_model_from_config

        stochastic_model = stochastic_model_from_config(config, contacts)
    if whole_body:
        from .wholebody_stage import run_whole_body

        return run_whole_body(config, mode, robot, contacts, stochastic_model, callback)
    ocp = build_ocp(config, robot, contacts, stochastic=stochastic_model)
    guess = simple_guess(ocp)
    result = solve_centroidal(config, mode, ocp, guess, callback)
    plan = motion_plan_from(config, mode, ocp, result)
    return PlanningOutcome(plan=plan, scp=result, ocp=ocp, stages=stages)


def motion_plan_from(
    config: PlannerConfig, mode: str, ocp: CentroidalOCP, result: ScpResult
) -> MotionPlan:
    """Package an SCP result as a MotionPlan with its metadata."""
    traj = result.trajectory
    meta = {
        "config": config.to_dict(),
        "mode": mode,
        "robot": config.robot,
        "gait": config.gait.type,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        **result_summary(result),
    }
    return MotionPlan(
        dt=ocp.dt,
        mass=ocp.mass,
        gravity=ocp.gravity,
        mu=ocp.mu,
        feet=ocp.feet,
        X=traj.X,
        forces=traj.forces,
        contact_active=ocp.active.copy(),
        contact_positions=ocp.positions.copy(),
        meta=meta,
        stochastic={k: np.asarray(v) for k, v in result.stochastic.items()},
    )
