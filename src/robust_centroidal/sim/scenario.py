"""Trial scenarios of the paper's Monte Carlo study (§4.1), as one frozen, validated config.

Two scenarios per gait:

* ``flat``: flat ground with reduced friction ``mu = 0.4`` and a random lateral push of 200 ms at
  the centre of the base, ``f_x, f_y ~ N(0, 15^2)`` N, starting after the first second;
* ``debris``: the same ground and push plus unplanned debris, boxes 2-3 cm high tilted 0-17 deg
  about x and y, scattered along the path.

The joint impedances of the PD law (19) depend on the gait and the scenario (paper §4.1):
trot ``Kp = 4`` (flat) / ``5`` (debris), bound ``Kp = 3`` / ``4.7``, ``Kd = 0.2`` everywhere.
Every number the simulation uses lives here, so that the simulation code has none of its own.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

from ..config import check_range
from ..errors import ConfigError

SCENARIO_NAMES = ("flat", "debris")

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


def _check_range(name: str, value: float, low: float, high: float) -> None:
    check_range(f"scenario.{name}", value, low, high)


def _check_interval(name: str, value: tuple[float, float], low: float, high: float) -> None:
    if not isinstance(value, tuple | list) or len(value) != 2:
        raise ConfigError(f"scenario.{name} must be a pair (min, max), got {value!r}")
    for bound in value:
        _check_range(name, bound, low, high)
    if value[0] > value[1]:
        raise ConfigError(f"scenario.{name} must have min <= max, got {tuple(value)}")


@dataclass(frozen=True)
class ScenarioConfig:
    """One trial scenario; defaults are the paper's ``flat`` trot scenario (§4.1).

    Attributes:
        name: ``'flat'`` or ``'debris'``.
        friction: lateral friction coefficient of the floor and the debris, mu (paper 0.4). The
            robot links get friction 1 so that Bullet's combined friction (the product) is mu.
        kp: joint stiffness of the PD law (19) [Nm/rad].
        kd: joint damping of the PD law (19) [Nm s/rad].
        push_sigma: standard deviation of the x and y push components [N] (paper 15).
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
        sim_dt: physics and control time step [s] (1 kHz).
        contact_force_min: normal force above which a foot counts as in contact and its force
            ratio is measured [N].
        ratio_skip_time: the largest force ratio ignores the first steps of this length [s]:
            Bullet's first contact solves at the initial state have large, spurious tangential
            impulses (a standing robot shows ||f_t|| / f_n = 0.35 at step 0, 0.15 at step 1,
            0.004 after).
        slip_speed: tangential foot speed above which a foot in contact counts as slipping
            [m/s].
        tracking_weights: weights of the squared CoM, linear and angular momentum errors in the
            centroidal tracking cost.
        restitution: restitution of floor and debris (0: Bullet multiplies it with the links').
    """

    name: str = "flat"
    friction: float = 0.4
    kp: float = PAPER_KP["trot"]["flat"]
    kd: float = PAPER_KD
    push_sigma: float = 15.0
    push_duration: float = 0.2
    push_start_min: float = 1.0
    push_recovery_time: float = 0.3
    debris_count: int = 0
    debris_height: tuple[float, float] = (0.02, 0.03)
    debris_tilt_deg: tuple[float, float] = (0.0, 17.0)
    debris_size: tuple[float, float] = (0.04, 0.08)
    debris_margin: float = 0.05
    debris_clearance: float = 0.02
    extra_time: float = 0.0
    fall_height: float = 0.08
    fall_tilt_deg: float = 60.0
    sim_dt: float = 0.001
    contact_force_min: float = 0.5
    ratio_skip_time: float = 0.005
    slip_speed: float = 0.02
    tracking_weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    restitution: float = 0.0

    def __post_init__(self) -> None:
        for name in ("debris_height", "debris_tilt_deg", "debris_size", "tracking_weights"):
            value = getattr(self, name)
            if isinstance(value, list):  # e.g. from YAML: keep the config hashable
                object.__setattr__(self, name, tuple(value))
        if self.name not in SCENARIO_NAMES:
            raise ConfigError(
                f"scenario.name must be one of {list(SCENARIO_NAMES)}, got {self.name!r}"
            )
        _check_range("friction", self.friction, 1e-3, 10.0)
        _check_range("kp", self.kp, 0.0, 1e3)
        _check_range("kd", self.kd, 0.0, 1e2)
        _check_range("push_sigma", self.push_sigma, 0.0, 1e4)
        _check_range("push_duration", self.push_duration, 0.0, 10.0)
        _check_range("push_start_min", self.push_start_min, 0.0, 1e3)
        _check_range("push_recovery_time", self.push_recovery_time, 0.0, 60.0)
        if not isinstance(self.debris_count, int) or isinstance(self.debris_count, bool):
            raise ConfigError(
                f"scenario.debris_count must be an integer, got {self.debris_count!r}"
            )
        _check_range("debris_count", self.debris_count, 0, 10_000)
        _check_interval("debris_height", self.debris_height, 1e-3, 0.5)
        _check_interval("debris_tilt_deg", self.debris_tilt_deg, 0.0, 45.0)
        _check_interval("debris_size", self.debris_size, 1e-3, 1.0)
        _check_range("debris_margin", self.debris_margin, 0.0, 10.0)
        _check_range("debris_clearance", self.debris_clearance, 0.0, 1.0)
        _check_range("extra_time", self.extra_time, 0.0, 60.0)
        _check_range("fall_height", self.fall_height, 0.0, 10.0)
        _check_range("fall_tilt_deg", self.fall_tilt_deg, 0.0, 180.0)
        _check_range("sim_dt", self.sim_dt, 1e-5, 0.01)
        _check_range("contact_force_min", self.contact_force_min, 0.0, 1e3)
        _check_range("ratio_skip_time", self.ratio_skip_time, 0.0, 10.0)
        _check_range("slip_speed", self.slip_speed, 0.0, 10.0)
        if not isinstance(self.tracking_weights, tuple | list) or len(self.tracking_weights) != 3:
            raise ConfigError(
                f"scenario.tracking_weights must be 3 numbers (c, l, kappa), "
                f"got {self.tracking_weights!r}"
            )
        for w in self.tracking_weights:
            _check_range("tracking_weights", w, 0.0, 1e6)
        _check_range("restitution", self.restitution, 0.0, 1.0)

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-serializable dict of the fields (tuples become lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    def with_(self, **changes: Any) -> ScenarioConfig:
        """Copy with some fields changed (validated again)."""
        return replace(self, **changes)


def scenario_for(gait_type: str, name: str) -> ScenarioConfig:
    """The paper's scenario ``name`` (``'flat'`` | ``'debris'``) for a gait (§4.1).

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
