"""Planning pipeline (paper Fig. 1) as plain function composition on in-memory objects:

robot, gait -> ContactPlan -> [whole-body DDP warm start] -> SCP (nominal | stochastic)
            -> [whole-body DDP tracking] -> MotionPlan
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .centroidal.problem import CentroidalOCP, Trajectory, build_ocp, simple_guess
from .centroidal.scp import ScpResult, result_summary, solve_scp
from .config.planner import PLANNER_MODES, PlannerConfig
from .config.uncertainty import UncertaintyParams
from .contact.gaits import ContactPlan, make_contact_plan
from .errors import ConfigError
from .plans.motion import MotionPlan
from .robot.model import RobotModel, load_robot
from .wholebody.result import WholeBodyResult

log = logging.getLogger(__name__)


@dataclass
class PlanningOutcome:
    """Everything a planning run produced: the plan plus the solver results behind it."""

    plan: MotionPlan
    scp: ScpResult
    ocp: CentroidalOCP
    stages: dict[str, WholeBodyResult] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        """The SCP and every whole-body stage converged."""
        return self.scp.converged and all(stage.converged for stage in self.stages.values())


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
    raise ConfigError(f"mode must be one of {list(PLANNER_MODES)}, got {mode!r}")


def plan_motion(
    config: PlannerConfig,
    mode: str = "nominal",
    whole_body: bool = False,
    callback: Callable[..., None] | None = None,
) -> PlanningOutcome:
    """Plan a motion for ``config`` (robot, gait, weights) with the chosen SCP mode."""
    if mode not in PLANNER_MODES:
        raise ConfigError(f"mode must be one of {list(PLANNER_MODES)}, got {mode!r}")
    robot = load_robot(config.robot)
    contacts = make_contact_plan(config.gait, robot.feet0, robot.feet)
    uncertainty = None
    if mode == "stochastic":
        uncertainty = config.uncertainty
    if whole_body:
        return _plan_whole_body(config, mode, robot, contacts, uncertainty, callback)
    ocp = build_ocp(config, robot, contacts, uncertainty=uncertainty)
    guess = simple_guess(ocp)
    result = solve_centroidal(config, mode, ocp, guess, callback)
    plan = motion_plan_from(config, mode, ocp, result)
    return PlanningOutcome(plan=plan, scp=result, ocp=ocp)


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
        "cost": ocp.cost(traj),  # the final objective (5a)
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
        stochastic=result.stochastic.arrays() if result.stochastic is not None else {},
    )


# --------------------------------------------------------------------------------------------
# whole-body alternation (paper Fig. 1)
# --------------------------------------------------------------------------------------------


def _plan_whole_body(
    config: PlannerConfig,
    mode: str,
    robot: RobotModel,
    contacts: ContactPlan,
    uncertainty: UncertaintyParams | None,
    callback: Callable[..., None] | None,
) -> PlanningOutcome:
    """DDP warm start -> SCP -> DDP tracking, repeated while the consensus improves."""
    from .wholebody.alternation import plan_whole_body

    opts = config.wholebody

    def centroidal(
        reference: np.ndarray | None, guess: Trajectory
    ) -> tuple[CentroidalOCP, ScpResult]:
        ocp = build_ocp(config, robot, contacts, X_ref=reference, uncertainty=uncertainty)
        return ocp, solve_centroidal(config, mode, ocp, guess, callback)

    warm, alternation = plan_whole_body(robot, contacts, opts, centroidal)
    best = alternation.best
    plan = motion_plan_from(config, mode, best.ocp, best.scp)
    stages: dict[str, WholeBodyResult] = {"warm_start": warm}
    wholebody_meta = {
        "warm_start": warm.summary(),
        "rounds": [r.record() for r in alternation.rounds],
        "consensus": best.consensus,
        "scp_reference": opts.scp_reference,
        "weights": dataclasses.asdict(opts.weights),
    }
    arrays = {}
    track = best.tracking
    if track is not None:
        stages["tracking"] = track
        wholebody_meta["tracking"] = track.summary()
        arrays = {
            "q": track.q,
            "v": track.v,
            "tau": track.tau,
            "wholebody_forces": track.forces,
            "wholebody_centroidal": track.X,
        }
    meta = {**plan.meta, "wholebody": wholebody_meta}
    plan = dataclasses.replace(plan, meta=meta).with_whole_body(**arrays)
    return PlanningOutcome(plan=plan, scp=best.scp, ocp=best.ocp, stages=stages)
