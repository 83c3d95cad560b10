"""Gait generators: pure functions from gait parameters and nominal foot positions to a ContactPlan.

Knot convention: the horizon has ``N`` control intervals ``[t_k, t_k + dt)``, ``k = 0..N-1``, and
``N + 1`` state knots. ``active[k, i]`` says foot ``i`` may push during interval ``k``. A foot that
swings during intervals ``k0 .. k0 + S - 1`` lifts off at ``t_k0`` and touches down at ``t_{k0+S}``
on its new position; it is in contact again from interval ``k0 + S`` on.

Schedule: ``support_knots`` of four-foot support, then ``n_steps`` gait cycles; each cycle swings
every group of the gait once (trot: FL+HR then FR+HL; pace: FL+HL then FR+HR; bound: FL+FR then
HL+HR), each swing lasting ``step_knots`` and followed by ``support_knots`` of four-foot support.
With the paper's values (15-knot swings, 5-knot supports, 4 cycles) ``N = 5 + 4 * 2 * 20 = 165``.
Every swing moves its foot forward by ``step_length``; ``stand`` has the same timing and no swing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..validation import Choice, Integer, Number, Section, setting

#: Swing groups per gait, as indices into the feet ordered FL, FR, HL, HR.
_SWING_GROUPS: dict[str, tuple[tuple[int, ...], ...]] = {
    "trot": ((0, 3), (1, 2)),
    "pace": ((0, 2), (1, 3)),
    "bound": ((0, 1), (2, 3)),
    "stand": ((), ()),
}
GAIT_TYPES = tuple(_SWING_GROUPS)


@dataclass(frozen=True)
class GaitParams(Section):
    """Gait timing and geometry (config section ``gait``)."""

    section = "gait"
    #: written by ``PlannerConfig.to_dict`` (and so in config hashes) only when not at default
    LATE_FIELDS = ("vertical_landing",)

    type: str = setting("trot", Choice(GAIT_TYPES))
    step_length: float = setting(0.12, Number(0.0, 1.0, unit="m"))
    step_height: float = setting(0.1, Number(0.0, 0.5, unit="m"))
    step_knots: int = setting(15, Integer(1))
    support_knots: int = setting(5, Integer(1))
    n_steps: int = setting(4, Integer(1))
    dt: float = setting(0.01, Number(1e-4, 0.1, unit="s"))
    #: the share of every swing at its end in which the foot only descends: its horizontal
    #: motion (minimum jerk) ends that much before the touch-down, so that a foot arriving
    #: early (a block, a late body) meets the floor moving down, not along it; 0: the
    #: horizontal motion lasts the whole swing (the paper's curve)
    vertical_landing: float = setting(0.0, Number(0.0, 0.5))

    @property
    def n_knots(self) -> int:
        groups = len(_SWING_GROUPS[self.type])
        return self.support_knots + self.n_steps * groups * (self.step_knots + self.support_knots)

    @property
    def distance(self) -> float:
        """Distance every foot (and so the CoM) travels forward over the plan."""
        return 0.0 if self.type == "stand" else self.n_steps * self.step_length


@dataclass(frozen=True, eq=False)
class ContactPlan:
    """Fixed contact sequence of one motion (time-major arrays).

    Attributes:
        dt: knot spacing in s.
        feet: foot frame names, in the order of the force vector.
        active: [N, n_f] bool, foot in contact during interval k.
        positions: [N, n_f, 3] contact positions (for a swing foot: where it will land).
        orientations: [N, n_f, 3, 3] contact frames in the world (columns: tangent x, y, normal).
        foot_positions: [N+1, n_f, 3] reference foot positions at the knots (swing curves).
        foot_velocities: [N+1, n_f, 3] their time derivatives.
        gait: the parameters that made the plan.
    """

    dt: float
    feet: tuple[str, ...]
    active: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    foot_positions: np.ndarray
    foot_velocities: np.ndarray
    gait: GaitParams

    @property
    def n_knots(self) -> int:
        return int(self.active.shape[0])

    @property
    def n_feet(self) -> int:
        return int(self.active.shape[1])

    @property
    def duration(self) -> float:
        return self.n_knots * self.dt

    def swing_intervals(self) -> list[tuple[int, int, int]]:
        """(foot, first swing interval, touchdown knot) of every swing, in time order."""
        out = []
        for i in range(self.n_feet):
            a = self.active[:, i]
            k = 0
            while k < len(a):
                if not a[k]:
                    k0 = k
                    while k < len(a) and not a[k]:
                        k += 1
                    out.append((i, k0, k))
                else:
                    k += 1
        return sorted(out, key=lambda t: (t[1], t[0]))


def _swing_profile(
    s: np.ndarray, duration: float, vertical_landing: float = 0.0
) -> tuple[np.ndarray, ...]:
    """Horizontal phase (minimum jerk over the first ``1 - vertical_landing`` of the swing) and
    vertical bump, with zero velocity at both ends; ``s`` [n] the swing's progress in [0, 1]."""
    span = 1.0 - vertical_landing
    r = np.minimum(s / span, 1.0)  # s itself for vertical_landing 0
    h = 10 * r**3 - 15 * r**4 + 6 * r**5
    dh = (30 * r**2 - 60 * r**3 + 30 * r**4) / (duration * span)
    b = 64 * s**3 * (1 - s) ** 3
    db = 64 * (3 * s**2 * (1 - s) ** 3 - 3 * s**3 * (1 - s) ** 2) / duration
    return h, dh, b, db


def make_contact_plan(
    params: GaitParams, feet0: np.ndarray, feet: tuple[str, ...] | None = None
) -> ContactPlan:
    """Build the contact plan of a gait from the nominal foot positions ``feet0`` [n_f, 3]."""
    feet0 = np.asarray(feet0, dtype=float)
    n_f = feet0.shape[0]
    if n_f != 4:
        raise ConfigError(f"gaits are defined for 4 feet, the robot has {n_f}")
    groups = _SWING_GROUPS[params.type]
    N = params.n_knots
    S, D = params.step_knots, params.support_knots
    active = np.ones((N, n_f), dtype=bool)
    foot_pos = np.repeat(feet0[None], N + 1, axis=0)
    foot_vel = np.zeros((N + 1, n_f, 3))
    current = feet0.copy()
    k = D
    s = np.arange(S + 1) / S
    h, dh, b, db = _swing_profile(s, S * params.dt, params.vertical_landing)
    for _ in range(params.n_steps):
        for group in groups:
            for i in group:
                active[k : k + S, i] = False
                start = current[i].copy()
                end = start + np.array([params.step_length, 0.0, 0.0])
                seg = start + np.outer(h, end - start)
                seg[:, 2] += params.step_height * b
                foot_pos[k : k + S + 1, i] = seg
                foot_vel[k : k + S + 1, i] = np.outer(dh, end - start)
                foot_vel[k : k + S + 1, i, 2] += params.step_height * db
                foot_pos[k + S :, i] = end
                current[i] = end
            k += S + D
    # Contact position of interval k: the foot's position at the end of the interval's phase
    # (for a swing foot the touchdown point, for a stance foot where it stands).
    positions = np.empty((N, n_f, 3))
    for i in range(n_f):
        landing = foot_pos[N, i]
        for kk in range(N - 1, -1, -1):
            if active[kk, i]:
                landing = foot_pos[kk, i]
            positions[kk, i] = landing
    orientations = np.broadcast_to(np.eye(3), (N, n_f, 3, 3)).copy()
    names = tuple(feet) if feet is not None else ("FL", "FR", "HL", "HR")
    return ContactPlan(
        dt=params.dt,
        feet=names,
        active=active,
        positions=positions,
        orientations=orientations,
        foot_positions=foot_pos,
        foot_velocities=foot_vel,
        gait=params,
    )
