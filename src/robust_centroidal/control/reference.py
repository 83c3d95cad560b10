"""What a controller needs from a plan, independent of the plan's container type.

A :class:`FeedbackReference` holds the arrays of one whole-body plan (``N`` intervals of ``dt``,
``n_f`` feet, Pinocchio conventions) and the plan's feedback policy (paper §3.2)

    u_k = v_k + K_k (x_k - s_k),      x = (c, l, kappa)

with ``s_k`` the planned centroidal states ``X``, ``v_k`` the planned forces and ``K_k`` the gains
``K``. Its constructor reads any plan object by attribute or key (``MotionPlan``, the simulator's
plan, an open ``.npz``), so the controllers do not depend on the plan type.

Time at the controller rate: control step ``s`` is at ``t_s = s * dt_sim``; with ``r = dt /
dt_sim`` steps per interval it lies in interval ``k = s // r``. Knot quantities (states, ``q``,
``v``) are interpolated linearly between knots ``k`` and ``k+1``, interval quantities (forces,
gains, contacts, torques) are held over the interval (zero-order hold). After the plan's end the
last knot and the last interval are held. :func:`lerp_knots` and :func:`hold_intervals` are the
one home of these two rules.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import PlanFileError

#: Relative tolerance of time-grid arithmetic: a ratio of time steps counts as an integer, and a
#: time as on a grid point, within this many grid steps (float round-off of sums of dt).
GRID_TOL = 1e-6


@runtime_checkable
class PlanLike(Protocol):
    """What the controllers read from a plan object (a ``MotionPlan``, or a view of one):
    centroidal states ``X`` [N+1, 9], contact forces ``forces`` [N, n_f, 3], the contact
    schedule ``contact_active`` [N, n_f] and positions ``contact_positions`` [N, n_f, 3], the
    knot period ``dt`` [s] and the friction coefficient ``mu``. Read where present: ``mass``,
    ``gravity`` [3], ``feet``, ``meta`` (its ``config``), ``uncertainty``; whole-body plans also
    ``q``, ``v``, ``tau`` (:meth:`FeedbackReference.from_plan`, which reads mappings too)."""

    X: np.ndarray
    forces: np.ndarray
    contact_active: np.ndarray
    contact_positions: np.ndarray
    dt: float
    mu: float


#: Tolerance on dt_plan / dt_sim being an integer.
_RATIO_TOL = 1e-6


def steps_per_knot(plan_dt: float, sim_dt: float) -> int:
    """Integer number of controller steps per plan interval; PlanFileError if not an integer."""
    ratio = plan_dt / sim_dt
    if abs(ratio - round(ratio)) > GRID_TOL * ratio or round(ratio) < 1:
        raise PlanFileError(f"plan dt {plan_dt} is not a multiple of the simulator dt {sim_dt}")
    return int(round(ratio))


def lerp_knots(x: np.ndarray, ratio: int, extra_steps: int = 0) -> np.ndarray:
    """Knot values ``x`` [N+1, ...] at every step: [N * ratio + extra_steps, ...].

    Row ``k * ratio + j`` is ``(1 - j / ratio) x[k] + (j / ratio) x[k+1]``; the rows after the
    plan's end repeat ``x[N]``.
    """
    n = x.shape[0] - 1
    flat = x.reshape(n + 1, -1)
    frac = (np.arange(ratio) / ratio)[None, :, None]  # [1, ratio, 1]
    inner = ((1.0 - frac) * flat[:-1, None, :] + frac * flat[1:, None, :]).reshape(n * ratio, -1)
    tail = np.ones((extra_steps, 1)) * flat[-1]
    return np.vstack([inner, tail]).reshape((n * ratio + extra_steps,) + x.shape[1:])


def hold_intervals(u: np.ndarray, ratio: int, extra_steps: int = 0) -> np.ndarray:
    """Interval values ``u`` [N, ...] held at every step: [N * ratio + extra_steps, ...]."""
    flat = u.reshape(u.shape[0], -1)
    tail = np.ones((extra_steps, 1)) * flat[-1]
    out = np.vstack([np.repeat(flat, ratio, axis=0), tail])
    return out.reshape((out.shape[0],) + u.shape[1:])


def interval_index(n_intervals: int, ratio: int, n_steps: int) -> np.ndarray:
    """Interval ``min(s // ratio, N - 1)`` of every step ``s`` [n_steps] (int)."""
    return np.minimum(np.arange(n_steps) // ratio, n_intervals - 1)


def _lookup(plan: Any, name: str) -> Any:
    """``name`` of a plan: attribute or key, also in its ``wholebody`` / ``stochastic`` parts."""
    containers = [plan]
    if not isinstance(plan, Mapping):
        containers += [getattr(plan, "wholebody", None), getattr(plan, "stochastic", None)]
    for box in containers:
        if box is None:
            continue
        if isinstance(box, Mapping):
            if name in box and box[name] is not None:
                return box[name]
        else:
            try:
                value = getattr(box, name, None)
            except PlanFileError:  # e.g. a plan's whole-body property without whole-body arrays
                value = None
            if value is not None:
                return value
    return None


def _meta(plan: Any) -> dict[str, Any]:
    raw = _lookup(plan, "meta")
    if raw is None:
        return {}
    if isinstance(raw, Mapping):
        return dict(raw)
    import json

    try:
        meta = json.loads(str(np.asarray(raw).item() if isinstance(raw, np.ndarray) else raw))
    except (json.JSONDecodeError, ValueError) as exc:
        raise PlanFileError(f"plan meta is not valid JSON ({exc})") from None
    return meta if isinstance(meta, dict) else {}


def _array(plan: Any, name: str, dtype: Any = float) -> np.ndarray | None:
    value = _lookup(plan, name)
    return None if value is None else np.array(value, dtype=dtype)


@dataclass(frozen=True, eq=False)
class FeedbackReference:
    """The plan as the controllers see it (shapes: ``N`` intervals, ``n_f`` feet).

    Attributes:
        dt: knot period [s].
        mu: friction coefficient of the plan's pyramids.
        mass: robot mass of the plan [kg] (NaN if the plan does not say).
        feet: foot frame names, the order of the force arrays.
        q: [N+1, nq] configurations (base position, quaternion (x, y, z, w), joints).
        v: [N+1, nv] velocities (LOCAL base twist, joints).
        tau: [N, nj] feed-forward joint torques.
        X: [N+1, 9] planned centroidal states s_k = (c, l, kappa).
        forces: [N, n_f, 3] planned forces v_k (world), or None.
        contact_active: [N, n_f] bool contact schedule, or None.
        contact_positions: [N, n_f, 3] planned contact points, or None.
        K: [N, 3 n_f, 9] feedback gains of the policy, or None (see :meth:`with_gains`).
        gains_source: ``"plan"`` (stored by the stochastic planner) or ``"lqr"`` (computed by
            :func:`robust_centroidal.stochastic.policy_gains_for_plan`) or ``"none"``.
        uncertainty: the plan's config section ``uncertainty`` (LQR weights), or None.
        config: the plan's whole planner config (``meta["config"]``, a mapping), or None
            (an MPC re-plans with its cost weights and constraints).
        gravity: [3] the plan's gravity, or None (the robot model's).
        friction_backoffs: [N, n_f, 5] the stochastic plan's friction back-offs eta (12b;
            its backed-off pyramid ``G v <= -eta``), or None (a nominal plan).
        state_covariance: [N+1, 9, 9] the stochastic plan's state covariances (11b), or None.
    """

    dt: float
    mu: float
    mass: float
    feet: tuple[str, ...]
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    X: np.ndarray
    forces: np.ndarray | None = None
    contact_active: np.ndarray | None = None
    contact_positions: np.ndarray | None = None
    K: np.ndarray | None = None
    gains_source: str = "none"
    uncertainty: Mapping[str, Any] | None = None
    config: Mapping[str, Any] | None = None
    gravity: np.ndarray | None = None
    friction_backoffs: np.ndarray | None = None
    state_covariance: np.ndarray | None = None

    @property
    def n_intervals(self) -> int:
        """N, the number of control intervals."""
        return int(self.tau.shape[0])

    @property
    def n_feet(self) -> int:
        return len(self.feet)

    @property
    def duration(self) -> float:
        return self.n_intervals * self.dt

    @classmethod
    def from_plan(cls, plan: PlanLike | Mapping[str, Any]) -> FeedbackReference:
        """Read a plan object (attributes or keys; see the class docstring for the fields).

        ``X`` is read as such or assembled from ``com``, ``linear_momentum``,
        ``angular_momentum``; ``K`` from ``feedback_gains``; ``mu`` from the plan or its
        ``meta.config.constraints.mu`` (else the config default).

        Raises:
            PlanFileError: no whole-body arrays ``q, v, tau``, or inconsistent shapes.
        """
        q, v, tau = (_array(plan, k) for k in ("q", "v", "tau"))
        if q is None or v is None or tau is None:
            raise PlanFileError(
                "the plan has no whole-body arrays q, v, tau: run `robust-centroidal plan ... "
                "--whole-body`"
            )
        X = _array(plan, "X")
        if X is None:
            parts = [_array(plan, k) for k in ("com", "linear_momentum", "angular_momentum")]
            if any(p is None for p in parts):
                raise PlanFileError("the plan has no centroidal states (com, momenta)")
            X = np.hstack(parts)
        meta = _meta(plan)
        config = meta.get("config") if isinstance(meta.get("config"), Mapping) else {}
        mu = _lookup(plan, "mu")
        if mu is None:
            from ..config.planner import ConstraintParams

            mu = (config.get("constraints") or {}).get("mu", ConstraintParams().mu)
        mass = _lookup(plan, "mass")
        feet = _lookup(plan, "feet")
        active = _array(plan, "contact_active", dtype=bool)
        K = _array(plan, "feedback_gains")
        ref = cls(
            dt=float(np.asarray(_lookup(plan, "dt"))),
            mu=float(mu),
            mass=float("nan") if mass is None else float(np.asarray(mass)),
            feet=() if feet is None else tuple(str(f) for f in np.atleast_1d(feet)),
            q=q,
            v=v,
            tau=tau,
            X=X,
            forces=_array(plan, "forces"),
            contact_active=active,
            contact_positions=_array(plan, "contact_positions"),
            K=K,
            gains_source="plan" if K is not None else "none",
            uncertainty=config.get("uncertainty"),
            config=dict(config) or None,
            gravity=_array(plan, "gravity"),
            friction_backoffs=_array(plan, "friction_backoffs"),
            state_covariance=_array(plan, "state_covariance"),
        )
        ref.check()
        return ref

    def check(self) -> None:
        """Raise PlanFileError if the array shapes disagree."""
        n = self.n_intervals
        expect = {"q": (n + 1, None), "v": (n + 1, None), "X": (n + 1, 9)}
        for key, (rows, cols) in expect.items():
            arr = getattr(self, key)
            if arr.ndim != 2 or arr.shape[0] != rows or (cols is not None and arr.shape[1] != cols):
                raise PlanFileError(f"plan {key} must have {rows} rows, got shape {arr.shape}")
        n_f = self.n_feet
        for key, shape in (
            ("forces", (n, n_f, 3)),
            ("contact_active", (n, n_f)),
            ("contact_positions", (n, n_f, 3)),
            ("K", (n, 3 * n_f, 9)),
            ("friction_backoffs", (n, n_f, 5)),
            ("state_covariance", (n + 1, 9, 9)),
        ):
            arr = getattr(self, key)
            if arr is not None and arr.shape != shape:
                raise PlanFileError(f"plan {key} must be {list(shape)}, got {list(arr.shape)}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise PlanFileError(f"plan dt must be > 0, got {self.dt}")
        if not (np.isfinite(self.mu) and self.mu > 0):
            raise PlanFileError(f"plan mu must be > 0, got {self.mu}")

    def require_contacts(self) -> None:
        """Raise PlanFileError unless the plan has forces, contacts and feet (force control)."""
        missing = [
            k for k in ("forces", "contact_active", "contact_positions") if getattr(self, k) is None
        ]
        if not self.feet:
            missing.append("feet")
        if missing:
            raise PlanFileError(
                f"force control needs the plan's {', '.join(missing)}; this plan has none"
            )

    def with_gains(self, mass: float | None = None) -> FeedbackReference:
        """This reference with gains: its own, or TV-LQR gains along its trajectory.

        The gains are those the stochastic planner designs
        (:func:`robust_centroidal.stochastic.policy_gains_for_plan`) with the plan's
        ``uncertainty`` LQR weights and terminal rule; ``mass`` replaces a missing (NaN) plan
        mass, a plan without gravity gets the robot model's.

        Raises:
            PlanFileError: no forces, contacts or mass; ConfigError: an invalid ``uncertainty``
                section or a stationary terminal weight that cannot be computed.
        """
        if self.K is not None:
            return self
        from ..robot.model import GRAVITY
        from ..stochastic import UncertaintyParams, policy_gains_for_plan

        self.require_contacts()
        m = self.mass if np.isfinite(self.mass) else mass
        if m is None or not np.isfinite(m):
            raise PlanFileError("the plan has no mass: cannot design its feedback gains")
        params = UncertaintyParams.from_dict(dict(self.uncertainty or {}))
        g = GRAVITY if self.gravity is None else self.gravity
        K = policy_gains_for_plan(replace(self, mass=float(m), gravity=g), params)
        return replace(self, K=K, gains_source="lqr")
