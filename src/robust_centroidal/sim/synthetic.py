"""Synthetic whole-body plans for tests, benchmarks and the campaign's synthetic planner."""

from __future__ import annotations

import numpy as np

from ..plans.motion import MotionPlan
from ..robot.model import RobotModel


def gravity_compensation(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint torques [nj] holding ``q`` still with equal vertical foot forces m g / n_f.

    Solves the joint rows of ``rnea(q, 0, 0) = sum_i J_i^T f_i + S^T tau`` with
    ``f_i = (0, 0, m g / n_f)`` (foot linear Jacobians in LOCAL_WORLD_ALIGNED). Returns the
    torques and the foot forces [n_f, 3] (world).
    """
    import pinocchio as pin

    model, data = robot.model, robot.create_data()
    weight = -robot.mass * float(robot.gravity[2])
    forces = np.tile([0.0, 0.0, weight / robot.n_feet], (robot.n_feet, 1))
    gen = pin.rnea(model, data, q, np.zeros(model.nv), np.zeros(model.nv)).copy()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    for fid, f in zip(robot.foot_ids, forces, strict=True):
        jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        gen -= jac.T @ f
    return gen[6:], forces


def standing_plan(
    robot: RobotModel, n_intervals: int = 165, dt: float = 0.01, mu: float = 0.5
) -> MotionPlan:
    """A plan that stands still at ``robot.q0`` for ``n_intervals`` knots of ``dt``.

    q = q0 repeated, v = 0, tau = :func:`gravity_compensation`, forces m g / 4 per foot, the CoM
    and zero momenta from Pinocchio; ``mu`` is recorded as the plan's friction coefficient.
    """
    tau, forces = gravity_compensation(robot, robot.q0)
    n_f = robot.n_feet
    X = np.zeros((n_intervals + 1, 9))
    X[:, 0:3] = robot.com0
    meta = {"config": {"robot": robot.name, "gait": {"type": "stand"}}, "mode": "synthetic"}
    return MotionPlan(
        dt=dt,
        mass=robot.mass,
        gravity=np.asarray(robot.gravity, dtype=float),
        mu=mu,
        feet=tuple(robot.feet),
        X=X,
        forces=np.tile(forces, (n_intervals, 1, 1)),
        contact_active=np.ones((n_intervals, n_f), dtype=bool),
        contact_positions=np.tile(robot.feet0, (n_intervals, 1, 1)),
        meta=meta,
        wholebody={
            "q": np.tile(robot.q0, (n_intervals + 1, 1)),
            "v": np.zeros((n_intervals + 1, robot.model.nv)),
            "tau": np.tile(tau, (n_intervals, 1)),
        },
    )
