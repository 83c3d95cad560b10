"""Versioned save / load of plan files (NumPy ``.npz`` with a JSON ``meta`` string).

Plan file format (``format_version`` 1), SI units, world frame, time-major:

==========================  ==================  ===============================================
key                         shape               meaning
==========================  ==================  ===============================================
``dt``                      ()                  knot spacing [s]
``mass``                    ()                  robot mass [kg]
``gravity``                 (3,)                gravity vector [m/s^2]
``mu``                      ()                  friction coefficient used by the planner
``feet``                    (n_f,) str          foot frame names, order of the force arrays
``com``                     (N+1, 3)            CoM position [m]
``linear_momentum``         (N+1, 3)            [kg m/s]
``angular_momentum``        (N+1, 3)            about the CoM [kg m^2/s]
``forces``                  (N, n_f, 3)         contact forces on interval k [N]
``contact_active``          (N, n_f) bool       foot in contact on interval k
``contact_positions``       (N, n_f, 3)         contact points [m]
``meta``                    () str              JSON: config, mode, status, iterations,
                                                solve_time_s, version, format_version, ...
==========================  ==================  ===============================================

Stochastic plans add ``feedback_gains`` (N, 3 n_f, 9), ``state_covariance`` (N+1, 9, 9),
``sigma_w`` (9, 9), ``sigma_theta`` (n_f, 3, 3), ``friction_backoffs`` (N, n_f, 5) and
``risk_per_foot`` (n_f,). Whole-body plans add ``q`` (N+1, nq), ``v`` (N+1, nv), ``tau``
(N, n_joints), ``wholebody_forces`` (N, n_f, 3) and ``wholebody_centroidal`` (N+1, 9), the
centroidal state of (q, v); ``meta["wholebody"]`` holds the solver statuses and the consensus
residual of every alternation round.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .errors import PlanFileError
from .plan import MotionPlan

FORMAT_VERSION = 1
CORE_KEYS = (
    "dt",
    "mass",
    "gravity",
    "mu",
    "feet",
    "com",
    "linear_momentum",
    "angular_momentum",
    "forces",
    "contact_active",
    "contact_positions",
    "meta",
)
STOCHASTIC_KEYS = (
    "feedback_gains",
    "state_covariance",
    "sigma_w",
    "sigma_theta",
    "friction_backoffs",
    "risk_per_foot",
)
WHOLEBODY_KEYS = ("q", "v", "tau", "wholebody_forces", "wholebody_centroidal")


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if hasattr(obj, "value"):
        return obj.value
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def plan_to_arrays(plan: MotionPlan) -> dict[str, np.ndarray]:
    from . import __version__

    meta = dict(plan.meta)
    meta.setdefault("version", __version__)
    meta["format_version"] = FORMAT_VERSION
    out: dict[str, np.ndarray] = {
        "dt": np.float64(plan.dt),
        "mass": np.float64(plan.mass),
        "gravity": np.asarray(plan.gravity, dtype=float),
        "mu": np.float64(plan.mu),
        "feet": np.array(plan.feet),
        "com": plan.com,
        "linear_momentum": plan.linear_momentum,
        "angular_momentum": plan.angular_momentum,
        "forces": plan.forces,
        "contact_active": plan.contact_active.astype(bool),
        "contact_positions": plan.contact_positions,
        "meta": np.array(json.dumps(meta, default=_json_default)),
    }
    out.update({k: np.asarray(v) for k, v in plan.stochastic.items()})
    out.update({k: np.asarray(v) for k, v in plan.wholebody.items()})
    return out


def save_plan(plan: MotionPlan, path: str | Path) -> Path:
    """Write a plan file; the parent directory is created if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **plan_to_arrays(plan))
    tmp.replace(path)
    return path


def load_plan(path: str | Path) -> MotionPlan:
    """Read a plan file written by :func:`save_plan`, checking its keys and shapes."""
    path = Path(path)
    if not path.is_file():
        raise PlanFileError(f"plan file {path} does not exist")
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise PlanFileError(f"{path} is not a readable .npz plan file ({exc})") from None
    with data:
        missing = [k for k in CORE_KEYS if k not in data.files]
        if missing:
            raise PlanFileError(f"plan file {path} lacks the keys {', '.join(missing)}")
        arrays = {k: data[k] for k in data.files}
    X = np.hstack([arrays["com"], arrays["linear_momentum"], arrays["angular_momentum"]])
    forces = arrays["forces"]
    N = forces.shape[0]
    if X.shape[0] != N + 1:
        raise PlanFileError(f"{path}: com has {X.shape[0]} knots, forces {N}: expected N+1 and N")
    return MotionPlan(
        dt=float(arrays["dt"]),
        mass=float(arrays["mass"]),
        gravity=arrays["gravity"],
        mu=float(arrays["mu"]),
        feet=tuple(str(f) for f in arrays["feet"]),
        X=X,
        forces=forces,
        contact_active=arrays["contact_active"].astype(bool),
        contact_positions=arrays["contact_positions"],
        meta=json.loads(str(arrays["meta"])),
        stochastic={k: arrays[k] for k in STOCHASTIC_KEYS if k in arrays},
        wholebody={k: arrays[k] for k in WHOLEBODY_KEYS if k in arrays},
    )
