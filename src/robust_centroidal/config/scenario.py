"""Trial scenarios of the paper's Monte Carlo study (§4.1), as one frozen, validated config.

Two scenarios per gait:

* ``flat``: flat ground with reduced friction ``mu = 0.4`` and a random lateral push of 200 ms at
  the centre of the base, ``f_x, f_y ~ N(0, 15^2)`` N, starting after the first second;
* ``debris``: the same ground and push plus unplanned debris, boxes 2-3 cm high tilted 0-17 deg
  about x and y, scattered along the path.

The joint impedances of the PD law (19) depend on the gait and the scenario (paper §4.1):
trot ``Kp = 4`` (flat) / ``5`` (debris), bound ``Kp = 3`` / ``4.7``, ``Kd = 0.2`` everywhere.
Every number the simulation uses lives here, so that the simulation code has none of its own.

Other robots. These are Solo12's numbers. For another robot, :func:`scenario_for` carries them
over by the dynamic-similarity rule of :mod:`robust_centroidal.robot.scaling`
(:data:`ROBOT_SCALED`):
the push sigma is the same 61 % of the robot's weight (the paper: 15 N, "60 % of the robot
weight"), the debris the same 6-9 % of its leg length (the paper: 2-3 cm, "6.6-10 % of the
robot's leg length", measured on a 0.3 m leg; ours is 0.325 m hip to foot), the push timing in
Froude time, the PD gains with the torque (``m g L``) and damping scales, the fall height, the
contact and slip thresholds and the tracking-cost weights in the robot's units (so the tracking
cost is in Solo12 units for every robot). Solo12 itself keeps the paper's exact numbers.

Similarity holds only as far as the robots are alike in shape (stance width, leg posture, mass
distribution), and they are not: the same 61 % push is a larger disturbance for some robots than
for others (``docs/decisions/trial_scenario_thresholds.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

from ..errors import ConfigError
from ..validation import (
    Choice,
    Integer,
    Interval,
    Number,
    Section,
    Vector,
    check_keys,
    check_mapping,
    setting,
)

SCENARIO_NAMES = ("flat", "debris")
#: The physics engines a trial can run in (:mod:`robust_centroidal.sim.engine`).
ENGINE_NAMES = ("pybullet", "mujoco")
#: The engine of a scenario that names none (and of every trial stored before engines existed).
DEFAULT_ENGINE = "pybullet"

#: Joint stiffness Kp [Nm/rad] per gait and scenario (paper §4.1). The paper gives trot and bound;
#: pace and stand (no swing, used for tests and benchmarks) take the trot values.
PAPER_KP: dict[str, dict[str, float]] = {
    "trot": {"flat": 4.0, "debris": 5.0},
    "bound": {"flat": 3.0, "debris": 4.7},
    "pace": {"flat": 4.0, "debris": 5.0},
    "stand": {"flat": 4.0, "debris": 5.0},
}
#: Joint damping Kd [Nm s/rad], the same for every gait and scenario (paper §4.1).
PAPER_KD = 0.2
#: Number of debris boxes of the ``debris`` scenario (the paper does not state it).
PAPER_DEBRIS_COUNT = 40
#: The horizontal axes a push may act along (the paper's push: both).
PUSH_AXES = ("x", "y")


def _push_axes(name: str, value: Any) -> tuple[str, ...]:
    """A non-empty set of :data:`PUSH_AXES`, returned in their order (``[y, x]`` -> ``(x, y)``)."""
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list | tuple) or not value:
        raise ConfigError(f"{name} must be a non-empty list of {list(PUSH_AXES)}, got {value!r}")
    for axis in value:
        if axis not in PUSH_AXES:
            raise ConfigError(f"{name} entries must be one of {list(PUSH_AXES)}, got {axis!r}")
    if len(set(value)) != len(value):
        raise ConfigError(f"{name} names an axis twice, got {list(value)!r}")
    return tuple(a for a in PUSH_AXES if a in value)


@dataclass(frozen=True)
class ScenarioConfig(Section):
    """One trial scenario; defaults are the paper's ``flat`` trot scenario (§4.1).

    Attributes:
        name: ``'flat'`` or ``'debris'``.
        friction: lateral friction coefficient of the floor and the debris, mu (paper 0.4). The
            robot links get friction 1 so that Bullet's combined friction (the product) is mu.
        kp: joint stiffness of the PD law (19) [Nm/rad].
        kd: joint damping of the PD law (19) [Nm s/rad].
        push_sigma: standard deviation of the x and y push components [N] (paper 15).
        push_axes: the world axes the push acts along, ``("x", "y")`` (the paper's planar push,
            default) or one of them: ``("y",)`` is the lateral-only push of the authors'
            published code (which draws ``N(0, 15 I)``, i.e. ``push_sigma = 3.87`` N).
        push_duration: push length [s] (paper 0.2).
        push_start_min: earliest push start [s] (paper: after the first second).
        push_recovery_time: how long after the push ends its window lasts for the metric
            ``slippage_outside_push`` (slip outside the push and this recovery time) [s].
        debris_count: number of debris boxes (0 for ``flat``).
        debris_height: (min, max) box thickness [m] (paper 0.02-0.03).
        debris_tilt_deg: (min, max) absolute tilt about x and about y [deg] (paper 0-17).
        debris_size: (min, max) side length of a box in x and y [m].
        debris_margin: how far beyond the first and last foot positions debris is spread [m].
        debris_clearance: a box whose footprint comes closer than this to a foot of the first
            knot is left out, so that the robot does not start inside debris [m].
        extra_time: time simulated after the plan ends, holding its last knot [s].
        fall_height: the robot has fallen when its base is lower than this above the floor [m].
        fall_tilt_deg: ... or when its base z axis tilts more than this from the vertical [deg].
        fall_contact_time: ... or when a leg link other than a foot has pressed on the floor
            for this long [s] (an instant for the body: its base or a link welded to it touching
            the floor or the debris is a fall at once): long enough that a plan's brief knee
            graze is no fall, shorter than a leg resting on the floor after a push
            (``docs/decisions/trial_scenario_thresholds.md``). A lower leg on a debris box is a
            foot standing on the box, not a fall.
        sim_dt: physics and control time step [s] (1 kHz).
        contact_force_min: normal force above which a foot counts as in contact and its force
            ratio is measured [N].
        ratio_skip_time: the largest force ratio ignores the first steps of this length [s]:
            Bullet's first contact solves at the initial state have large, spurious tangential
            impulses (``docs/decisions/trial_scenario_thresholds.md``).
        slip_speed: tangential foot speed above which a foot in contact counts as slipping
            [m/s].
        tracking_weights: weights of the squared CoM, linear and angular momentum errors in the
            centroidal tracking cost.
        restitution: restitution of floor and debris (0: Bullet multiplies it with the links';
            MuJoCo's contacts have no restitution, only 0 runs there).
        engine: the physics engine of the trial, ``"pybullet"`` or ``"mujoco"``
            (:mod:`robust_centroidal.sim.engine`).
    """

    section = "scenario"

    name: str = setting("flat", Choice(SCENARIO_NAMES))
    friction: float = setting(0.4, Number(1e-3, 10.0))
    kp: float = setting(PAPER_KP["trot"]["flat"], Number(0.0, 1e3))
    kd: float = setting(PAPER_KD, Number(0.0, 1e2))
    push_sigma: float = setting(15.0, Number(0.0, 1e4))
    push_axes: tuple[str, ...] = setting(PUSH_AXES, _push_axes)
    push_duration: float = setting(0.2, Number(0.0, 10.0))
    push_start_min: float = setting(1.0, Number(0.0, 1e3))
    push_recovery_time: float = setting(0.3, Number(0.0, 60.0))
    debris_count: int = setting(0, Integer(0, 10_000))
    debris_height: tuple[float, float] = setting((0.02, 0.03), Interval(1e-3, 0.5))
    debris_tilt_deg: tuple[float, float] = setting((0.0, 17.0), Interval(0.0, 45.0))
    debris_size: tuple[float, float] = setting((0.04, 0.08), Interval(1e-3, 1.0))
    debris_margin: float = setting(0.05, Number(0.0, 10.0))
    debris_clearance: float = setting(0.02, Number(0.0, 1.0))
    extra_time: float = setting(0.0, Number(0.0, 60.0))
    fall_height: float = setting(0.08, Number(0.0, 10.0))
    fall_tilt_deg: float = setting(60.0, Number(0.0, 180.0))
    fall_contact_time: float = setting(0.02, Number(0.0, 10.0))
    sim_dt: float = setting(0.001, Number(1e-5, 0.01))
    contact_force_min: float = setting(0.5, Number(0.0, 1e3))
    ratio_skip_time: float = setting(0.005, Number(0.0, 10.0))
    slip_speed: float = setting(0.02, Number(0.0, 10.0))
    tracking_weights: tuple[float, float, float] = setting(
        (1.0, 1.0, 1.0), Vector(3, Number(0.0, 1e6), ("c", "l", "kappa"))
    )
    restitution: float = setting(0.0, Number(0.0, 1.0))
    engine: str = setting(DEFAULT_ENGINE, Choice(ENGINE_NAMES))

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-serializable dict of the fields (tuples become lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    def check(self) -> None:
        if self.engine == "mujoco" and self.restitution != 0.0:
            raise ConfigError(
                f"scenario.restitution must be 0 with the mujoco engine (its contacts have no "
                f"restitution coefficient), got {self.restitution!r}"
            )

    def with_(self, **changes: Any) -> ScenarioConfig:
        """Copy with some fields changed (validated again)."""
        return replace(self, **changes)


#: Scenario fields that scale with the robot, and the
#: :class:`~robust_centroidal.robot.scaling.RobotScale`
#: quantity each scales with (``tracking_weights``: squared (c, l, kappa) scales, inverted).
ROBOT_SCALED: dict[str, str] = {
    "kp": "torque",
    "kd": "damping",
    "push_sigma": "force",
    "push_duration": "time",
    "push_start_min": "time",
    "push_recovery_time": "time",
    "debris_height": "length",
    "debris_size": "length",
    "debris_margin": "length",
    "debris_clearance": "length",
    "fall_height": "length",
    "fall_contact_time": "time",
    "contact_force_min": "force",
    "slip_speed": "velocity",
}


def scaled_to(scenario: ScenarioConfig, scale: Any) -> ScenarioConfig:
    """``scenario`` (Solo12's numbers) carried over to a robot of ratios ``scale``
    (:class:`~robust_centroidal.robot.scaling.RobotScale`) by :data:`ROBOT_SCALED`."""
    changes: dict[str, Any] = {}
    for key, quantity in ROBOT_SCALED.items():
        factor = getattr(scale, quantity)
        value = getattr(scenario, key)
        changes[key] = (
            tuple(v * factor for v in value) if isinstance(value, tuple) else (value * factor)
        )
    c, l, k = scale.length, scale.linear_momentum, scale.angular_momentum
    w = scenario.tracking_weights
    changes["tracking_weights"] = (w[0] / c**2, w[1] / l**2, w[2] / k**2)
    return scenario.with_(**changes)


def paper_scenario(gait_type: str, name: str) -> ScenarioConfig:
    """The paper's scenario ``name`` (``'flat'`` | ``'debris'``) for a gait, Solo12's numbers
    (§4.1).

    Raises:
        ConfigError: unknown scenario name or gait type, listing the valid ones.
    """
    if name not in SCENARIO_NAMES:
        raise ConfigError(
            f"unknown scenario {name!r}; valid scenarios: {', '.join(SCENARIO_NAMES)}"
        )
    if gait_type not in PAPER_KP:
        raise ConfigError(
            f"no paper gains for gait {gait_type!r}; valid gait types: {', '.join(PAPER_KP)}"
        )
    debris = PAPER_DEBRIS_COUNT if name == "debris" else 0
    return ScenarioConfig(name=name, kp=PAPER_KP[gait_type][name], kd=PAPER_KD, debris_count=debris)


#: The fields a scenario override may change (the name is the scenario's own).
OVERRIDE_KEYS = tuple(k for k in ScenarioConfig.keys() if k != "name")


def check_override_keys(overrides: Mapping[str, Any], section: str) -> None:
    """Reject unknown keys of scenario overrides: fields for every scenario, or per scenario
    under its name (``{extra_time: 0.5, debris: {debris_count: 60}}``)."""
    check_mapping(section, overrides)
    for key, sub in overrides.items():
        if key in SCENARIO_NAMES:
            check_mapping(f"{section}.{key}", sub)
            check_keys(sub, OVERRIDE_KEYS, f"{section}.{key}")
    common = {k: v for k, v in overrides.items() if k not in SCENARIO_NAMES}
    check_keys(common, (*OVERRIDE_KEYS, *SCENARIO_NAMES), section)


def overridden(
    scenario: ScenarioConfig, overrides: Mapping[str, Any], section: str = "simulation"
) -> ScenarioConfig:
    """``scenario`` with the common overrides and those under its own name (absolute values:
    they are not scaled); a bad value is a ConfigError prefixed with ``section``."""
    common = {k: v for k, v in overrides.items() if k not in SCENARIO_NAMES}
    changes = {**common, **dict(overrides.get(scenario.name) or {})}
    try:
        return scenario.with_(**changes)
    except ConfigError as exc:
        raise ConfigError(f"{section}: {exc}") from None


def check_overrides(gait_type: str, overrides: Mapping[str, Any], section: str) -> dict[str, Any]:
    """Validate scenario overrides against the paper scenarios of the gait (Solo12's numbers:
    every scenario is built with them, so that a bad value fails here); a plain dict of them."""
    check_override_keys(overrides, section)
    if gait_type in PAPER_KP:
        for name in SCENARIO_NAMES:
            overridden(paper_scenario(gait_type, name), overrides, section)
    return dict(overrides)
