"""The PD law (19) of the simulator, now the controller ``pd`` of :mod:`robust_centroidal.control`.

Kept for the names older code imports; :func:`resample_plan` resamples a plan's joint references
exactly as :class:`robust_centroidal.control.Pd` does.
"""

from __future__ import annotations

from typing import Any

from ..control.pd import JointReference, joint_reference, pd_torques
from ..control.reference import steps_per_knot


def resample_plan(plan: Any, sim_dt: float, extra_steps: int = 0) -> JointReference:
    """The plan's joint references at the simulator rate (``S = N * ratio + extra_steps`` rows)."""
    return joint_reference(plan.q, plan.v, plan.tau, plan.dt, sim_dt, extra_steps)


__all__ = ["JointReference", "pd_torques", "resample_plan", "steps_per_knot"]
