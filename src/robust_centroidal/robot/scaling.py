"""Dynamic similarity: the one rule that carries Solo12's numbers over to another robot.

The paper tunes everything for Solo12 (2.5 kg, legs of 0.325 m). Another quadruped gets the
numbers of a DYNAMICALLY SIMILAR motion: one with the same Froude number ``v^2 / (g L)``, the
same shape of gait measured in leg lengths, and loads that are the same fraction of its weight.
With the length ratio ``lam = L / L_ref`` (leg lengths, :attr:`RobotModel.leg_length`) and the
mass ratio ``mu = m / m_ref`` under the same gravity, every quantity scales with a power of the
two (:class:`RobotScale`):

===========================  =================  =============================================
quantity                     scale              used for
===========================  =================  =============================================
length                       lam                step length and height, sigma_theta, debris
time                         sqrt(lam)          swing and support durations (knots at fixed dt)
velocity                     sqrt(lam)          slip speed threshold
force, weight                mu                 push sigma, force weights, contact threshold
linear momentum              mu sqrt(lam)       momentum weights and sigma_w
angular momentum             mu lam^1.5         angular momentum weights, sigma_w, trust region
joint torque, stiffness      mu lam             PD stiffness Kp (Nm/rad) and torque weights
joint damping                mu lam^1.5         PD damping Kd (Nm s/rad)
===========================  =================  =============================================

A quadratic cost weight on a quantity of scale ``s`` is divided by ``s^2``, an L1 weight by ``s``,
a standard deviation multiplied by ``s``, so every term of every cost keeps its value relative
to the others and the totals stay of Solo12's magnitude (solver tolerances carry over).
Dimensionless numbers (friction coefficients, risks, reach in leg lengths, knot period, number of
steps) are kept. The reference robot scales to itself exactly: its numbers are the paper's.

:func:`scale_config` applies the rule to a planner config mapping; the shipped per-robot
configs (``anymal_trot`` ...) are its output for ``solo12_trot`` and ``solo12_bound`` (written by
``robust-centroidal derive-config``; ``tests/test_robots.py`` checks that they still are).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError
from .model import RobotModel

#: The robot the paper's numbers belong to.
REFERENCE_ROBOT = "solo12"


@dataclass(frozen=True)
class RobotScale:
    """Ratios of a robot to the reference robot, and the scale of each derived quantity.

    Attributes:
        length: leg length ratio ``lam`` (> 0).
        mass: mass ratio ``mu`` (> 0).
    """

    length: float
    mass: float

    def __post_init__(self) -> None:
        for name in ("length", "mass"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"scale.{name} must be a finite number > 0, got {value!r}")

    @property
    def time(self) -> float:
        return math.sqrt(self.length)

    @property
    def velocity(self) -> float:
        return math.sqrt(self.length)

    @property
    def force(self) -> float:
        return self.mass

    @property
    def linear_momentum(self) -> float:
        return self.mass * math.sqrt(self.length)

    @property
    def angular_momentum(self) -> float:
        return self.mass * self.length**1.5

    @property
    def torque(self) -> float:
        return self.mass * self.length

    @property
    def damping(self) -> float:
        """Scale of a joint damping (torque x time)."""
        return self.mass * self.length**1.5

    def centroidal(self) -> tuple[float, ...]:
        """Scales of the 9 centroidal state entries (c, l, kappa)."""
        return (self.length,) * 3 + (self.linear_momentum,) * 3 + (self.angular_momentum,) * 3

    def knots(self, reference_knots: int) -> int:
        """A duration of ``reference_knots`` knots (same dt) scaled in time, at least 1."""
        return max(1, round(reference_knots * self.time))


def robot_scale(robot: RobotModel, reference: RobotModel | None = None) -> RobotScale:
    """Ratios of ``robot`` to ``reference`` (default: the reference robot, Solo12)."""
    if reference is None:
        from .model import load_robot

        reference = load_robot(REFERENCE_ROBOT)
    return RobotScale(
        length=robot.leg_length / reference.leg_length, mass=robot.mass / reference.mass
    )


#: Damping of the contact dynamics of a robot with fewer than 3 joints per leg, times its mass
#: (dimensionless: the damping relative to the inverse mass 1/m in J M^-1 J^T); without it FDDP
#: fails on such a robot's rank-deficient contacts (docs/decisions/contact_damping.md).
CONTACT_DAMPING = 2.5e-3
#: Significant digits of a scaled value (the derived configs stay readable; 1e-4 relative).
SIGNIFICANT_DIGITS = 4


def _round(x: float) -> float:
    return float(f"{x:.{SIGNIFICANT_DIGITS}g}")


def _scaled(values: Any, factors: tuple[float, ...] | float, power: float, field: str) -> Any:
    """``values * factors**power`` for a number or a list (one factor per entry, or one),
    rounded to :data:`SIGNIFICANT_DIGITS`."""
    if isinstance(values, list | tuple):
        if isinstance(factors, tuple):
            if len(factors) != len(values):
                raise ConfigError(f"{field} must have {len(factors)} entries, got {len(values)}")
            return [_round(float(v) * f**power) for v, f in zip(values, factors, strict=True)]
        return [_round(float(v) * factors**power) for v in values]
    if isinstance(factors, tuple):
        raise ConfigError(f"{field} must be a list of {len(factors)} numbers, got {values!r}")
    return _round(float(values) * factors**power)


def _number(section: Mapping[str, Any], key: str, field: str) -> Any:
    value = section[key]
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, int | float | list | tuple):
        raise ConfigError(f"{field} must be a number, got {value!r}")
    return value


def _apply(data: dict[str, Any], section: str, rules: Mapping[str, tuple[Any, float]]) -> None:
    """Scale the keys of ``data[section]`` present in ``rules``: key -> (factor(s), power)."""
    block = data.get(section)
    if block is None:
        return
    if not isinstance(block, dict):
        raise ConfigError(f"section '{section}' must be a mapping, got {type(block).__name__}")
    for key, (factors, power) in rules.items():
        if key in block:
            field = f"{section}.{key}"
            block[key] = _scaled(_number(block, key, field), factors, power, field)


def _table1_weights(gait_type: str) -> dict[str, float]:
    """The whole-body weights a config of this gait type gets by default (paper Table 1)."""
    from dataclasses import asdict

    from ..config.wholebody import WholeBodyWeights

    return asdict(WholeBodyWeights.for_gait(gait_type))


def scale_config(data: Mapping[str, Any], robot: str, scale: RobotScale) -> dict[str, Any]:
    """The planner config mapping ``data`` (for the reference robot) carried over to ``robot``.

    Args:
        data: a parsed planner config (YAML mapping), e.g. ``solo12_trot``'s.
        robot: the example-robot-data name of the target robot.
        scale: its ratios to the reference robot (:func:`robot_scale`).

    Returns:
        a new mapping: ``robot`` and ``name`` (``<robot>_<gait type>``) set, the gait, cost, SCP
        trust region, uncertainty and whole-body weights scaled by the rule of the module
        docstring; everything else copied.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"a config must be a mapping of sections, got {type(data).__name__}")
    out = copy.deepcopy(dict(data))
    gait = out.setdefault("gait", {})
    if not isinstance(gait, dict):
        raise ConfigError(f"section 'gait' must be a mapping, got {type(gait).__name__}")
    out["robot"] = robot
    out["name"] = f"{robot}_{gait.get('type', 'trot')}"
    _scale_gait(out, scale)
    for section, rules in _planner_rules(scale).items():
        _apply(out, section, rules)
    _scale_wholebody_weights(out, scale)
    return out


def _scale_gait(out: dict[str, Any], s: RobotScale) -> None:
    """Step lengths and heights with the length, swing and support knots in Froude time."""
    _apply(out, "gait", {"step_length": (s.length, 1), "step_height": (s.length, 1)})
    gait = out["gait"]
    for key in ("step_knots", "support_knots"):
        if key in gait:
            value = gait[key]
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"gait.{key} must be an integer, got {value!r}")
            gait[key] = s.knots(value)


def _planner_rules(s: RobotScale) -> dict[str, dict[str, tuple[Any, float]]]:
    """The rules (factor(s), power) of the cost, SCP and uncertainty sections, by key."""
    return {
        "cost": {
            "com": (s.length, -2),
            "linear_momentum": (s.linear_momentum, -2),
            "angular_momentum": (s.angular_momentum, -2),
            "force_x": (s.force, -2),
            "force_y": (s.force, -2),
            "force_z": (s.force, -2),
        },
        # L1 trust region on kappa (15, 16g): radius in kappa units, weight per kappa unit; the
        # dynamics defect (largest on the momentum rows) and the friction rows (N) in their units
        "scp": {
            "trust_radius": (s.angular_momentum, 1),
            "trust_weight": (s.angular_momentum, -1),
            "defect_tol": (s.linear_momentum, 1),
            "constraint_tol": (s.force, 1),
        },
        "uncertainty": {
            "sigma_w": (s.centroidal(), 1),
            "sigma_theta": (s.length, 1),
            "lqr_q": (s.centroidal(), -2),
            "lqr_r": (s.force, -2),
        },
    }


def _scale_wholebody_weights(out: dict[str, Any], s: RobotScale) -> None:
    """The reference's effective whole-body weights (its own overrides on the gait's Table 1
    column), written out and scaled."""
    wholebody = out.setdefault("wholebody", {})
    if not isinstance(wholebody, dict):
        raise ConfigError(f"section 'wholebody' must be a mapping, got {type(wholebody).__name__}")
    gait_type = str(out["gait"].get("type", "trot"))
    wholebody["weights"] = {**_table1_weights(gait_type), **(wholebody.get("weights") or {})}
    _apply(
        wholebody,
        "weights",
        {
            "swing_foot": (s.length, -2),
            "com_tracking": (s.length, -2),
            "centroidal_tracking": (s.linear_momentum, -2),
            "force_tracking": (s.force, -2),
            "friction_cone": (s.force, -2),
            "control_reg": (s.torque, -2),
            "contact_impact": (s.velocity, -2),
            "force_regularization": (s.force, -2),
            "knee_clearance": (s.length, -2),
        },
    )


def derive_config(
    data: Mapping[str, Any], robot: RobotModel, reference: RobotModel | None = None
) -> dict[str, Any]:
    """:func:`scale_config` of ``data`` (a config of ``reference``, default Solo12) for ``robot``.

    For the reference robot itself every value is the reference's (the gait's whole-body
    weights are written out).
    """
    if reference is None:
        from .model import load_robot

        reference = load_robot(REFERENCE_ROBOT)
    scale = robot_scale(robot, reference)
    out = scale_config(data, robot.name, scale)
    if robot.leg_joints < 3:
        # 3-D point contacts on legs that cannot move a foot sideways: a rank-deficient
        # contact Jacobian, which the DDP's contact dynamics need damped (1/kg)
        settings = out["wholebody"].setdefault("settings", {})
        settings.setdefault("contact_damping", _round(CONTACT_DAMPING / robot.mass))
    return out
