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

        stochastic_model = stochastic_model_from_config(config)
    if whole_body:
        return _plan_whole_body(config, mode, robot, contacts, stochastic_model, callback)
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


# --------------------------------------------------------------------------------------------
# whole-body alternation (paper Fig. 1)
# --------------------------------------------------------------------------------------------

_WB_KEYS = ("weights", "settings", "rounds", "scp_reference")
#: what the SCP tracks: the whole-body warm start's centroidal trajectory (paper Fig. 1, Table 2)
#: or the gait's own reference (CoM over the supports, zero angular momentum; simple_guess)
SCP_REFERENCES = ("ddp", "gait")


@dataclass(frozen=True)
class WholeBodyOptions:
    """Config section ``wholebody``: Table 1 weights, solver settings and alternation rounds.

    ``rounds`` is the largest number of SCP -> tracking rounds; after the first, a round runs
    only while the consensus residual (CoM RMS between whole-body and SCP) keeps decreasing.
    ``scp_reference``: ``ddp`` (paper: the SCP tracks the warm start's centroidal trajectory) or
    ``gait`` (the SCP tracks the gait's reference and is only warm-started by the DDP). The DDP
    warm start's motion is gentle, so with ``ddp`` the nominal plans rarely load the friction
    cones and the chance constraints rarely bind; with ``gait`` they do (bound).
    """

    weights: Any
    settings: Any
    rounds: int = 1
    scp_reference: str = "ddp"


def wholebody_options(config: PlannerConfig) -> WholeBodyOptions:
    from .config import check_int
    from .wholebody import WholeBodySettings, WholeBodyWeights

    data = dict(config.extra.get("wholebody") or {})
    unknown = sorted(set(data) - set(_WB_KEYS))
    if unknown:
        raise ConfigError(
            f"unknown key(s) in 'wholebody': {', '.join(unknown)}; "
            f"valid keys: {', '.join(_WB_KEYS)}"
        )
    base = WholeBodyWeights.for_gait(config.gait.type)
    weights = WholeBodyWeights.from_dict(data.get("weights") or {}, base)
    settings = WholeBodySettings.from_dict(data.get("settings") or {})
    rounds = check_int("wholebody.rounds", data.get("rounds", 1), 1, 20)
    reference = data.get("scp_reference", "ddp")
    if reference not in SCP_REFERENCES:
        raise ConfigError(
            f"wholebody.scp_reference must be one of {list(SCP_REFERENCES)}, got {reference!r}"
        )
    return WholeBodyOptions(weights, settings, rounds, reference)


def _plan_whole_body(
    config: PlannerConfig,
    mode: str,
    robot: Any,
    contacts: Any,
    stochastic_model: Any,
    callback: Callable[..., None] | None,
) -> PlanningOutcome:
    """DDP warm start -> SCP -> DDP tracking, repeated while the consensus improves."""
    from .wholebody import consensus_residual, solve_tracking, solve_warm_start

    opts = wholebody_options(config)
    warm = solve_warm_start(robot, contacts, opts.weights, opts.settings)
    log.info("whole-body warm start: %s in %d iterations", warm.status.value, warm.iterations)
    guess = Trajectory(X=warm.X.copy(), U=warm.forces.reshape(warm.forces.shape[0], -1))
    reference = None if opts.scp_reference == "gait" else warm.X  # None: the gait's reference
    rounds: list[dict[str, Any]] = []
    best = None
    for r in range(opts.rounds):
        ocp = build_ocp(config, robot, contacts, X_ref=reference, stochastic=stochastic_model)
        scp = solve_centroidal(config, mode, ocp, guess, callback)
        if not scp.converged:
            best = best or (ocp, scp, None, {})
            if best[1] is scp:
                break
        X, F = scp.trajectory.X, scp.trajectory.forces
        init = best[2] if best and best[2] is not None else warm
        track = solve_tracking(robot, contacts, X, F, opts.weights, opts.settings, init=init)
        consensus = consensus_residual(track.X, X)
        rounds.append(
            {
                "round": r + 1,
                "scp_status": scp.status.value,
                "scp_iterations": scp.iterations,
                "tracking_status": track.status.value,
                "tracking_iterations": track.iterations,
                **consensus,
            }
        )
        log.info("alternation round %d: consensus %s", r + 1, consensus)
        if (
            best is not None
            and best[2] is not None
            and (consensus["com_rms"] >= best[3]["com_rms"])
        ):
            break
        best = (ocp, scp, track, consensus)
        if opts.scp_reference == "ddp":
            reference = track.X
        guess = scp.trajectory
    ocp, scp, track, consensus = best
    plan = motion_plan_from(config, mode, ocp, scp)
    stages: dict[str, Any] = {"warm_start": warm}
    plan.meta["wholebody"] = {
        "warm_start": _wb_summary(warm),
        "rounds": rounds,
        "consensus": consensus,
        "scp_reference": opts.scp_reference,
        "weights": dataclasses.asdict(opts.weights),
    }
    if track is not None:
        stages["tracking"] = track
        plan.meta["wholebody"]["tracking"] = _wb_summary(track)
        plan.wholebody = {
            "q": track.q,
            "v": track.v,
            "tau": track.tau,
            "wholebody_forces": track.forces,
            "wholebody_centroidal": track.X,
        }
    return PlanningOutcome(plan=plan, scp=scp, ocp=ocp, stages=stages)


def _wb_summary(result: Any) -> dict[str, Any]:
    return {
        "status": result.status.value,
        "iterations": result.iterations,
        "solve_time_s": result.solve_time_s,
        "cost": result.cost,
    }
