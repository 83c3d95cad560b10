"""Joint-space PD tracking of the whole-body plan, eq. (19) of the paper.

    tau = tau_ff + Kp (q_des - q) + Kd (v_des - v)            (on the joints only)

The plan is given at knots ``t_k = k * dt_plan`` (10 ms); the controller runs at the simulator
rate (1 kHz). The references are resampled once, before the rollout, into arrays indexed by the
control step ``s`` at ``t_s = s * dt_sim``: joint positions and velocities are interpolated
linearly between knots, the feed-forward torque ``tau[k]`` is held over ``[t_k, t_{k+1})``
(zero-order hold, as the plan's controls are piecewise constant). After the plan's end the last
knot (``q[N]``, ``v[N]``) and the last torque ``tau[N-1]`` are held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import PlanFileError
from ..plan import MotionPlan

#: Tolerance on dt_plan / dt_sim being an integer.
_RATIO_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class JointReference:
    """Joint references at every control step ``s = 0 .. S-1``.

    Attributes:
        q: desired joint positions [S, nj].
        v: desired joint velocities [S, nj].
        tau: feed-forward joint torques [S, nj].
        ratio: simulator steps per plan interval.
    """

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    ratio: int

    @property
    def n_steps(self) -> int:
        return int(self.q.shape[0])


def steps_per_knot(plan_dt: float, sim_dt: float) -> int:
    """Integer number of simulator steps per plan interval; PlanFileError if not an integer."""
    ratio = plan_dt / sim_dt
    if abs(ratio - round(ratio)) > _RATIO_TOL * ratio or round(ratio) < 1:
        raise PlanFileError(f"plan dt {plan_dt} is not a multiple of the simulator dt {sim_dt}")
    return int(round(ratio))


def resample_plan(plan: MotionPlan, sim_dt: float, extra_steps: int = 0) -> JointReference:
    """Resample the plan's joint references at the simulator rate.

    Args:
        plan: the whole-body plan, ``q`` [N+1, nq], ``v`` [N+1, nv], ``tau`` [N, nj].
        sim_dt: control period [s].
        extra_steps: steps appended after the plan's end (holding its last knot).

    Returns:
        JointReference with ``S = N * ratio + extra_steps`` rows.
    """
    ratio = steps_per_knot(plan.dt, sim_dt)
    n = plan.n_intervals
    qj, vj = plan.q[:, 7:], plan.v[:, 6:]
    frac = (np.arange(ratio) / ratio)[None, :, None]  # [1, ratio, 1]

    def lerp(x: np.ndarray) -> np.ndarray:
        return ((1.0 - frac) * x[:-1, None, :] + frac * x[1:, None, :]).reshape(n * ratio, -1)

    tail = np.ones((extra_steps, 1))
    q = np.vstack([lerp(qj), tail * qj[-1]])
    v = np.vstack([lerp(vj), tail * vj[-1]])
    tau = np.vstack([np.repeat(plan.tau, ratio, axis=0), tail * plan.tau[-1]])
    return JointReference(q=q, v=v, tau=tau, ratio=ratio)


def pd_torques(
    tau_ff: np.ndarray,
    q_des: np.ndarray,
    v_des: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    kp: float,
    kd: float,
) -> np.ndarray:
    """Joint torques of eq. (19), all arrays [nj] (or batched [..., nj])."""
    return tau_ff + kp * (q_des - q) + kd * (v_des - v)
