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
``sigma_w`` (9, 9), ``sigma_theta`` (n_f, 3, 3), ``friction_backoffs`` (N, n_f, 5),
``risk_per_foot`` (n_f,), ``risk_per_face`` (N, n_f, 5), the face risks of the allocation (each
(knot, foot)'s sum <= its foot's risk), and ``mu_sigma`` (), the std of the floor's friction
coefficient; files written before the last two read as the uniform split and 0. ``meta["cost"]``
is the final objective (5a) of the SCP (absent in older files). Whole-body plans add ``q``
(N+1, nq), ``v`` (N+1, nv), ``tau`` (N, n_joints), ``wholebody_forces`` (N, n_f, 3) and
``wholebody_centroidal`` (N+1, 9), the centroidal state of (q, v); ``meta["wholebody"]`` holds
the solver statuses and the consensus residual of every alternation round.

Files of format 1 written before the one plan type (the campaign's synthetic standing plans) lack
``gravity``, ``mu`` and ``meta["format_version"]``: they read with gravity ``(0, 0, -9.81)`` and
``mu`` NaN. A file of a newer format than this version knows is refused.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PlanFileError
from .motion import WHOLEBODY_KEYS, MotionPlan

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
#: Core keys that files of format 1 may lack, and what they read as.
OPTIONAL_DEFAULTS = {"gravity": (0.0, 0.0, -9.81), "mu": float("nan")}
STOCHASTIC_KEYS = (
    "feedback_gains",
    "state_covariance",
    "sigma_w",
    "sigma_theta",
    "friction_backoffs",
    "risk_per_foot",
    "risk_per_face",
    "mu_sigma",
)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if hasattr(obj, "value"):
        return obj.value
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def plan_to_arrays(plan: MotionPlan) -> dict[str, np.ndarray]:
    """The arrays of a plan file (for ``np.savez``; see the module docstring)."""
    from .. import __version__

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


def _parse_meta(raw: Any, source: str) -> dict[str, Any]:
    try:
        meta = json.loads(str(np.asarray(raw).item() if isinstance(raw, np.ndarray) else raw))
    except (json.JSONDecodeError, ValueError) as exc:
        raise PlanFileError(f"plan file {source}: meta is not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise PlanFileError(f"plan file {source}: meta must be a JSON object")
    version = meta.get("format_version", 1)
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise PlanFileError(
            f"plan file {source} has format_version {version!r}; this version reads up to "
            f"{FORMAT_VERSION}: update robust-centroidal"
        )
    return meta


def plan_from_arrays(
    data: Mapping[str, Any], source: str = "plan", whole_body: bool = False
) -> MotionPlan:
    """Validate the arrays of a plan file (an open ``.npz`` or a dict) into a MotionPlan.

    With ``whole_body`` the plan must also carry ``q, v, tau`` and name its robot (what the
    simulator needs); see :func:`check_whole_body`.

    Raises:
        PlanFileError: missing keys or inconsistent shapes, naming them.
    """
    if whole_body:
        missing = [k for k in ("q", "v", "tau") if k not in data]
        if missing:
            raise PlanFileError(
                f"plan file {source} has no whole-body keys q, v, tau "
                f"(missing: {', '.join(missing)}): run `robust-centroidal plan ... --whole-body`"
            )
    missing = [k for k in CORE_KEYS if k not in data and k not in OPTIONAL_DEFAULTS]
    if missing:
        raise PlanFileError(f"plan file {source} lacks the keys {', '.join(missing)}")
    arrays = {k: np.asarray(data[k]) for k in data}
    X = np.hstack(
        [np.asarray(arrays[k], dtype=float) for k in ("com", "linear_momentum", "angular_momentum")]
    )
    forces = np.asarray(arrays["forces"], dtype=float)
    N = forces.shape[0] if forces.ndim == 3 else -1
    if X.ndim != 2 or X.shape != (N + 1, 9):
        raise PlanFileError(
            f"plan file {source}: com and momenta must be [N+1, 3] and forces [N, n_f, 3], got "
            f"{X.shape[0]} knots and forces {forces.shape}"
        )
    n_f = forces.shape[1]
    active = arrays["contact_active"].astype(bool)
    positions = np.asarray(arrays["contact_positions"], dtype=float)
    if active.shape != (N, n_f) or positions.shape != (N, n_f, 3):
        raise PlanFileError(
            f"plan file {source}: contact_active must be [{N}, {n_f}] and contact_positions "
            f"[{N}, {n_f}, 3], got {active.shape} and {positions.shape}"
        )
    plan = MotionPlan(
        dt=float(arrays["dt"]),
        mass=float(arrays["mass"]),
        gravity=np.asarray(arrays.get("gravity", OPTIONAL_DEFAULTS["gravity"]), dtype=float),
        mu=float(arrays.get("mu", OPTIONAL_DEFAULTS["mu"])),
        feet=tuple(str(f) for f in np.atleast_1d(arrays["feet"])),
        X=X,
        forces=forces,
        contact_active=active,
        contact_positions=positions,
        meta=_parse_meta(arrays["meta"], source),
        stochastic={k: arrays[k] for k in STOCHASTIC_KEYS if k in arrays},
        wholebody={k: np.asarray(arrays[k], dtype=float) for k in WHOLEBODY_KEYS if k in arrays},
    )
    if not (np.isfinite(plan.dt) and plan.dt > 0):
        raise PlanFileError(f"plan file {source}: dt must be > 0, got {plan.dt}")
    if whole_body:
        check_whole_body(plan, source)
    return plan


def check_whole_body(plan: MotionPlan, source: str = "plan") -> None:
    """Raise PlanFileError unless ``plan`` has a whole-body trajectory the simulator can track:
    ``q, v, tau`` of consistent shapes and finite values, and a robot name in its meta."""
    if not plan.has_whole_body:
        missing = [k for k in ("q", "v", "tau") if k not in plan.wholebody]
        raise PlanFileError(
            f"plan {source} has no whole-body keys q, v, tau (missing: {', '.join(missing)}): "
            "run `robust-centroidal plan ... --whole-body`"
        )
    if plan.robot is None:
        raise PlanFileError(f"plan file {source}: meta has no config.robot (the robot name)")
    q, v, tau = plan.q, plan.v, plan.tau
    n = tau.shape[0] if tau.ndim == 2 else -1
    if n < 1:
        raise PlanFileError(f"{source}: tau must be [N, n_joints] with N >= 1, got {tau.shape}")
    if n != plan.n_knots:
        raise PlanFileError(f"{source}: tau has {n} intervals, the forces {plan.n_knots}")
    if q.ndim != 2 or q.shape[0] != n + 1:
        raise PlanFileError(f"{source}: q must be [N+1={n + 1}, nq], got {q.shape}")
    if v.ndim != 2 or v.shape != (n + 1, tau.shape[1] + 6):
        raise PlanFileError(f"{source}: v must be [N+1={n + 1}, {tau.shape[1] + 6}], got {v.shape}")
    if q.shape[1] != v.shape[1] + 1:
        raise PlanFileError(f"{source}: q {q.shape} and v {v.shape} disagree (nq != nv+1)")
    for key, value in (("q", q), ("v", v), ("tau", tau)):
        if not np.all(np.isfinite(value)):
            raise PlanFileError(f"{source}: {key} has non-finite values")


def save_plan(plan: MotionPlan, path: str | Path) -> Path:
    """Write a plan file; the parent directory is created if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **plan_to_arrays(plan))
    tmp.replace(path)
    return path


def load_plan(path: str | Path, whole_body: bool = False) -> MotionPlan:
    """Read a plan file written by :func:`save_plan`, checking its keys and shapes.

    With ``whole_body`` it must hold a whole-body trajectory (:func:`check_whole_body`), as the
    simulator needs.
    """
    path = Path(path)
    if not path.is_file():
        raise PlanFileError(f"plan file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise PlanFileError(f"{path} is not a readable .npz plan file ({exc})") from None
    return plan_from_arrays(arrays, source=str(path), whole_body=whole_body)


# --- trial files ----------------------------------------------------------------------------
# A trial file (``simulate --out``) holds the series of :mod:`robust_centroidal.sim.rollout` and
# a JSON ``meta``. ``meta["robot"]`` and ``meta["plan"]`` say which robot and plan it came from
# (:func:`plan_source`); files written before they existed lack both.


def config_digest(config: Mapping[str, Any], mode: str | None = None) -> str:
    """16 hex digits of the SHA-256 of a planner config mapping (keys sorted) and its mode."""
    import hashlib

    payload = {"config": dict(config), "mode": mode}
    text = json.dumps(payload, sort_keys=True, default=_json_default)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def plan_source(plan: MotionPlan) -> dict[str, Any]:
    """The trial-meta entries naming the plan a trial tracked.

    Returns ``{"robot": name, "plan": {"config": config name, "mode": planner mode,
    "config_hash": config_digest}}``; entries the plan's meta does not record are None (a plan
    without a config has no hash).
    """
    config = plan.meta.get("config")
    config = config if isinstance(config, Mapping) else None
    mode = plan.meta.get("mode")
    mode = mode if isinstance(mode, str) else None
    name = config.get("name") if config is not None else None
    return {
        "robot": plan.robot,
        "plan": {
            "config": name if isinstance(name, str) else None,
            "mode": mode,
            "config_hash": config_digest(config, mode) if config is not None else None,
        },
    }


def save_trial_file(
    series: Mapping[str, np.ndarray], meta: Mapping[str, Any], path: str | Path
) -> Path:
    """Write a trial file: the ``series`` arrays and ``meta`` as a JSON string (compressed npz);
    the parent directory is created if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(dict(meta), default=_json_default)
    np.savez_compressed(path, meta=np.array(text), **dict(series))
    return path
