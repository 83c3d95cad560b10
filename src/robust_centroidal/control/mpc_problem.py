"""The receding-horizon window of an offline plan: what the centroidal MPC solves at time ``t``.

An :class:`MpcReference` holds the offline plan (states ``X`` [Np+1, 9], forces ``U`` [Np, 3 n_f],
contact schedule and positions) and the constants of its OCP (mass, gravity, mu, reachability
box, cost weights). :func:`horizon_window` cuts the window of ``N`` intervals that starts at plan
knot ``k0``: the contact schedule, contact positions and references of the plan shifted in time;
past the plan's end the final stance is held (final contacts, final state, static forces).

Footholds: :func:`capture_point_offset` is the capture-point rule that moves a swing foot's next
touch-down by the capture-point error (CoM position error plus velocity error times
``sqrt(h / g)``); :func:`shift_next_touchdown` applies such
an offset to a window's contact positions.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..centroidal.problem import CentroidalOCP, Trajectory
from ..errors import PlanFileError
from .reference import PlanLike

if TYPE_CHECKING:
    from ..config.planner import PlannerConfig
    from ..robot.model import RobotModel


@dataclass(frozen=True, eq=False)
class MpcReference:
    """The offline plan as the MPC sees it (``Np`` intervals, ``n_f`` feet, SI units).

    Attributes:
        dt: knot period [s]; mass [kg]; gravity [3]; mu: friction coefficient; feet: names.
        reach: [3] CoM reachability half-widths (5e); state_weights [9], force_weights [3]:
            the OCP's cost weights (5a).
        X: [Np+1, 9] planned states; U: [Np, 3 n_f] planned forces.
        active: [Np, n_f] bool; positions: [Np, n_f, 3]; orientations: [Np, n_f, 3, 3].
        hold_forces: [3 n_f] static forces of the final stance at the final state (set up).
        state_covariance: [Np+1, 9, 9] the stochastic plan's state covariances, or None (the
            stochastic MPC's ``sigma0: plan``).
    """

    dt: float
    mass: float
    gravity: np.ndarray
    mu: float
    feet: tuple[str, ...]
    reach: np.ndarray
    state_weights: np.ndarray
    force_weights: np.ndarray
    X: np.ndarray
    U: np.ndarray
    active: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    hold_forces: np.ndarray | None = None
    state_covariance: np.ndarray | None = None

    def __post_init__(self) -> None:
        Np, n_f = self.active.shape
        shapes = {
            "X": (Np + 1, 9),
            "U": (Np, 3 * n_f),
            "positions": (Np, n_f, 3),
            "orientations": (Np, n_f, 3, 3),
        }
        for key, shape in shapes.items():
            got = list(np.shape(getattr(self, key)))
            if got != list(shape):
                raise PlanFileError(f"MPC reference {key} must be {list(shape)}, got {got}")
        if not self.active[-1].any():
            raise PlanFileError("MPC reference: no foot in contact at the plan's end")
        cov = self.state_covariance
        if cov is not None and list(np.shape(cov)) != [Np + 1, 9, 9]:
            want, got = [Np + 1, 9, 9], list(np.shape(cov))
            raise PlanFileError(f"MPC reference state_covariance must be {want}, got {got}")
        if self.hold_forces is None:
            f = static_forces(
                self.X[-1, :3], self.positions[-1], self.active[-1], self.mass, self.gravity
            )
            object.__setattr__(self, "hold_forces", f.ravel())

    @property
    def n_intervals(self) -> int:
        return int(self.active.shape[0])

    @property
    def n_feet(self) -> int:
        return int(self.active.shape[1])

    @classmethod
    def from_ocp(cls, ocp: CentroidalOCP, trajectory: Trajectory) -> MpcReference:
        """The reference of an offline problem and its solution (planner outputs)."""
        return cls(
            dt=float(ocp.dt),
            mass=float(ocp.mass),
            gravity=np.asarray(ocp.gravity, dtype=float),
            mu=float(ocp.mu),
            feet=tuple(ocp.feet),
            reach=np.asarray(ocp.reach, dtype=float),
            state_weights=np.asarray(ocp.state_weights, dtype=float),
            force_weights=np.asarray(ocp.force_weights, dtype=float),
            X=np.array(trajectory.X, dtype=float),
            U=np.array(trajectory.U, dtype=float),
            active=np.array(ocp.active, dtype=bool),
            positions=np.array(ocp.positions, dtype=float),
            orientations=np.array(ocp.orientations, dtype=float),
        )

    @classmethod
    def from_plan(
        cls, plan: PlanLike, robot: RobotModel, config: PlannerConfig | None = None
    ) -> MpcReference:
        """The reference of a plan object (``MotionPlan`` or anything with its attributes
        ``X``, ``forces``, ``contact_active``, ``contact_positions``, ``dt``, ``mu``, ``mass``)
        for a :class:`~robust_centroidal.robot.model.RobotModel`.

        ``config`` (a ``PlannerConfig``) gives the cost weights and the reach box; by default
        the plan's own (``meta["config"]``), else the defaults. Contact frames are flat ground.
        """
        from ..centroidal.problem import cost_weights, reach_limits
        from ..config.planner import PlannerConfig, config_from_dict

        if config is None:
            meta = getattr(plan, "meta", None) or {}
            raw = meta.get("config") if isinstance(meta, dict) else None
            config = config_from_dict(raw) if isinstance(raw, dict) else PlannerConfig()
        X = np.asarray(plan.X, dtype=float)
        forces = np.asarray(plan.forces, dtype=float)
        Np, n_f = forces.shape[:2]
        gravity = getattr(plan, "gravity", None)
        mass = getattr(plan, "mass", None)
        sw, fw = cost_weights(config.cost)
        return cls(
            dt=float(plan.dt),
            mass=float(robot.mass if mass is None or not np.isfinite(mass) else mass),
            gravity=np.asarray(robot.gravity if gravity is None else gravity, dtype=float),
            mu=float(plan.mu),
            feet=tuple(getattr(plan, "feet", None) or robot.feet),
            reach=reach_limits(robot, config.constraints.reach),
            state_weights=sw,
            force_weights=fw,
            X=X,
            U=forces.reshape(Np, 3 * n_f),
            active=np.asarray(plan.contact_active, dtype=bool),
            positions=np.asarray(plan.contact_positions, dtype=float),
            orientations=np.broadcast_to(np.eye(3), (Np, n_f, 3, 3)).copy(),
            state_covariance=_plan_covariance(plan),
        )


def _plan_covariance(plan: Any) -> np.ndarray | None:
    """A plan's ``state_covariance`` (an attribute, or a key of its ``stochastic`` part)."""
    cov = getattr(plan, "state_covariance", None)
    if cov is None:
        part = getattr(plan, "stochastic", None)
        cov = part.get("state_covariance") if isinstance(part, Mapping) else None
    return None if cov is None else np.asarray(cov, dtype=float)


@dataclass(frozen=True, eq=False)
class Window:
    """One horizon of ``N`` intervals from plan knot ``k0`` (time ``k0 dt``).

    ``intervals`` [N]: plan interval of each window interval (clipped at the plan's last);
    ``past_end`` [N] bool; ``active`` [N, n_f]; ``positions`` [N, n_f, 3]; ``orientations``
    [N, n_f, 3, 3]; ``X_ref`` [N+1, 9]; ``U_ref`` [N, 3 n_f] (zero for swing feet).
    """

    k0: int
    intervals: np.ndarray
    past_end: np.ndarray
    active: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    X_ref: np.ndarray
    U_ref: np.ndarray


def horizon_window(ref: MpcReference, k0: int, N: int) -> Window:
    """The window of ``N`` intervals starting at plan knot ``k0 >= 0`` (module docstring)."""
    if k0 < 0 or N < 1:
        raise ValueError(f"window needs k0 >= 0 and N >= 1, got k0={k0}, N={N}")
    Np = ref.n_intervals
    ki = k0 + np.arange(N)
    past = ki >= Np
    kc = np.minimum(ki, Np - 1)
    U_ref = ref.U[kc].copy()
    U_ref[past] = ref.hold_forces
    X_ref = ref.X[np.minimum(k0 + np.arange(N + 1), Np)].copy()
    active = ref.active[kc].copy()
    U_ref *= np.repeat(active, 3, axis=1)
    return Window(
        k0=int(k0),
        intervals=kc,
        past_end=past,
        active=active,
        positions=ref.positions[kc].copy(),
        orientations=ref.orientations[kc].copy(),
        X_ref=X_ref,
        U_ref=U_ref,
    )


def static_forces(
    com: np.ndarray, positions: np.ndarray, active: np.ndarray, mass: float, gravity: np.ndarray
) -> np.ndarray:
    """Least-norm contact forces [n_f, 3] that hold the robot still at ``com`` [3].

    The forces of the feet in contact (``active`` [n_f]) at ``positions`` [n_f, 3] balance
    gravity and produce no moment about the CoM: ``sum f = -m g``, ``sum (p - c) x f = 0``
    (the fixed point of (5b) at rest); swing feet carry zero.
    """
    from ..centroidal.dynamics import skew

    idx = np.flatnonzero(active)
    M = np.zeros((6, 3 * idx.size))
    for j, i in enumerate(idx):
        M[:3, 3 * j : 3 * j + 3] = np.eye(3)
        M[3:, 3 * j : 3 * j + 3] = skew(positions[i] - com)
    rhs = np.concatenate([-mass * np.asarray(gravity, dtype=float), np.zeros(3)])
    sol = np.linalg.lstsq(M, rhs, rcond=None)[0]
    out = np.zeros((positions.shape[0], 3))
    out[idx] = sol.reshape(-1, 3)
    return out


def configuration_table(active: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Distinct contact configurations of a schedule ``active`` [Np, n_f].

    Returns ``ids`` [Np] (the configuration of every interval) and, per configuration, a
    representative interval: the middle of its last occurrence (the final stance's is the
    plan's last interval).
    """
    keys, ids = np.unique(np.asarray(active, dtype=bool), axis=0, return_inverse=True)
    ids = np.asarray(ids).ravel()
    reps = []
    for c in range(keys.shape[0]):
        where = np.flatnonzero(ids == c)
        end = where[-1]
        start = end
        while start - 1 >= 0 and ids[start - 1] == c:
            start -= 1
        reps.append(int(end) if end == ids.size - 1 else int((start + end) // 2))
    return ids, reps


def capture_point_offset(
    velocity: np.ndarray,
    velocity_ref: np.ndarray,
    height: float,
    gravity: float,
    gain: float = 1.0,
    limit: float = 0.1,
    com_error: np.ndarray | None = None,
) -> np.ndarray:
    """Horizontal foothold offset [2] of the capture-point rule.

    ``gain * (dc + dv sqrt(h / g))_xy``: the instantaneous capture point ``c + v sqrt(h / g)``
    (linear inverted pendulum of height ``h``) minus the planned one, i.e. a CoM displaced by
    ``dc = com_error`` [>= 2] and moving faster than planned by ``dv = v - v_ref`` is caught by
    a step that much further along; the offset's norm is capped at ``limit`` [m] (``inf``: no
    cap). ``com_error`` None: zero. The one home of the rule: the MPC's adapted footholds
    (capped, the measured CoM height above the contact) and the wbc's step adaptation
    (uncapped, the plan's CoM height) both call it.
    """
    dv = np.asarray(velocity, dtype=float)[:2] - np.asarray(velocity_ref, dtype=float)[:2]
    off = gain * dv * math.sqrt(max(height, 0.0) / abs(gravity))
    if com_error is not None:
        off = off + gain * np.asarray(com_error, dtype=float)[:2]
    if limit < np.inf:  # (the wbc's uncapped rule skips the norm)
        norm = float(np.linalg.norm(off))
        if norm > limit:
            off *= limit / norm
    return off


def shift_next_touchdown(
    positions: np.ndarray, active: np.ndarray, foot: int, offset: np.ndarray
) -> tuple[np.ndarray, int]:
    """Move foot ``foot``'s next touch-down by ``offset`` [2] (horizontal) in a window.

    ``positions`` [N, n_f, 3] and ``active`` [N, n_f] of a window whose first interval has the
    foot in swing. The touch-down point is the contact position of the swing intervals and of
    the stance that follows, up to the next lift-off; those rows move, the rest stay.
    Returns the new positions and the window interval of that lift-off (``N`` if none).
    """
    a = np.asarray(active[:, foot], dtype=bool)
    if a[0]:
        raise ValueError(f"foot {foot} is in contact at the window's start: no touch-down to move")
    N = a.size
    landed = np.flatnonzero(a)
    end = N
    if landed.size:
        after = np.flatnonzero(~a[landed[0] :])
        end = int(landed[0] + after[0]) if after.size else N
    out = np.array(positions, dtype=float, copy=True)
    out[:end, foot, :2] += offset
    return out, end
