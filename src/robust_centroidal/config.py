"""Typed, frozen, validated configuration; the only module that reads or writes YAML.

A planner config has the sections ``robot`` (an example-robot-data name), ``gait``, ``cost``
(paper Table 2), ``constraints``, ``scp``, ``uncertainty`` (stochastic mode) and ``wholebody``
(paper Table 1). Shipped configs live in ``robust_centroidal/configs/*.yaml`` and load by name
(``solo12_trot``) or by path. Every value is checked on construction; a bad value raises
:class:`~robust_centroidal.errors.ConfigError` naming the field and its allowed range.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from .contact.gaits import GaitParams
from .errors import ConfigError
from .qp import QpSettings


def check_range(
    name: str,
    value: Any,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Return ``value`` as float if it is a finite number in the range, else raise ConfigError.

    Strings such as ``"1e4"`` are accepted: YAML 1.1 (PyYAML) reads exponent literals without a
    sign or a dot as strings.
    """
    value = coerce_number(value)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    bad = (lo is not None and (value <= lo if lo_open else value < lo)) or (
        hi is not None and (value >= hi if hi_open else value > hi)
    )
    if bad:
        if lo is not None and hi is None:
            rng = f"> {lo:g}" if lo_open else f">= {lo:g}"
        elif hi is not None and lo is None:
            rng = f"< {hi:g}" if hi_open else f"<= {hi:g}"
        else:
            rng = f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise ConfigError(f"{name} must be {rng}, got {value!r}")
    return float(value)


def coerce_number(value: Any) -> Any:
    """``"1e4"`` -> 10000.0; anything else unchanged."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def check_int(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be an integer, got {value!r}")
    if value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ConfigError(f"{name} must be {rng}, got {value!r}")
    return value


def build_section(cls: type, data: Any, section: str) -> Any:
    """Construct dataclass ``cls`` from a mapping, rejecting unknown keys by name."""
    if data is None:
        return cls()
    if dataclasses.is_dataclass(data) and isinstance(data, cls):
        return data
    if not isinstance(data, Mapping):
        raise ConfigError(f"section '{section}' must be a mapping, got {type(data).__name__}")
    valid = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(data) - set(valid))
    if unknown:
        raise ConfigError(
            f"unknown key(s) in '{section}': {', '.join(map(str, unknown))}; "
            f"valid keys: {', '.join(valid)}"
        )
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in data:
            value = data[f.name]
            if isinstance(value, list):
                value = tuple(coerce_number(v) for v in value)
            elif isinstance(f.default, float):
                value = coerce_number(value)
            kwargs[f.name] = value
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"invalid '{section}' section: {exc}") from None


@dataclass(frozen=True)
class CostWeights:
    """Centroidal SCP cost weights (paper Table 2); each a quadratic weight per knot."""

    com: float = 1e4
    linear_momentum: float = 1e3
    angular_momentum: float = 1e5
    force_x: float = 1e2
    force_y: float = 1e0
    force_z: float = 1e1

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            check_range(f"cost.{f.name}", getattr(self, f.name), 0.0)


@dataclass(frozen=True)
class ConstraintParams:
    """Friction coefficient (5c-5d) and CoM reachability box (5e).

    Reachability: for every foot in contact at knot k and each axis a = x, y, z,
    ``|c_k,a - p_i,a| <= hip_offset_a + reach_a * leg_length``: the CoM stays in a box around
    each stance foot as wide as the hip's offset from the CoM plus ``reach_a`` leg lengths.
    """

    mu: float = 0.5
    reach: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        check_range("constraints.mu", self.mu, 0.0, lo_open=True)
        if len(self.reach) != 3:
            raise ConfigError(f"constraints.reach must have 3 entries (x, y, z), got {self.reach}")
        for a, v in zip("xyz", self.reach, strict=True):
            check_range(f"constraints.reach[{a}]", v, 0.0, 10.0, lo_open=True)


@dataclass(frozen=True)
class ScpSettings:
    """Sequential convex programming settings (paper §3.4).

    The trust region is an L1 penalty of weight ``trust_weight`` (Table 2: 1e2) on the excess of
    ``|kappa - kappa^j|`` over ``trust_radius`` (15, 16g). A step is accepted when the ratio of
    actual to predicted merit decrease exceeds ``ratio_accept``; the radius grows by
    ``radius_grow`` when it exceeds ``ratio_good`` and shrinks by ``radius_shrink`` on rejection.
    Converged: dynamics defect <= ``defect_tol``, summed violation of the friction and
    reachability rows (with their back-offs) <= ``constraint_tol`` (N and m), and relative
    predicted decrease <= ``cost_tol``.
    """

    max_iterations: int = 30
    defect_tol: float = 1e-9
    cost_tol: float = 1e-6
    constraint_tol: float = 1e-6
    trust_radius: float = 0.05
    trust_weight: float = 1e2
    ratio_accept: float = 0.1
    ratio_good: float = 0.75
    radius_grow: float = 2.0
    radius_shrink: float = 0.5
    min_radius: float = 1e-8
    qp: QpSettings = field(default_factory=QpSettings)

    def __post_init__(self) -> None:
        check_int("scp.max_iterations", self.max_iterations, 1, 10000)
        check_range("scp.defect_tol", self.defect_tol, 0.0, 1.0, lo_open=True)
        check_range("scp.cost_tol", self.cost_tol, 0.0, 1.0, lo_open=True)
        check_range("scp.constraint_tol", self.constraint_tol, 0.0, 1.0, lo_open=True)
        check_range("scp.trust_radius", self.trust_radius, 0.0, lo_open=True)
        check_range("scp.trust_weight", self.trust_weight, 0.0, lo_open=True)
        check_range("scp.ratio_accept", self.ratio_accept, 0.0, 1.0, hi_open=True)
        check_range("scp.ratio_good", self.ratio_good, self.ratio_accept, 1.0)
        check_range("scp.radius_grow", self.radius_grow, 1.0)
        check_range("scp.radius_shrink", self.radius_shrink, 0.0, 1.0, lo_open=True, hi_open=True)
        check_range("scp.min_radius", self.min_radius, 0.0, lo_open=True)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None) -> ScpSettings:
        data = dict(data or {})
        qp = build_section(QpSettings, data.pop("qp", None), "scp.qp")
        settings = build_section(cls, data, "scp")
        return dataclasses.replace(settings, qp=qp)


@dataclass(frozen=True)
class PlannerConfig:
    """A whole planner configuration (one YAML file)."""

    name: str = "custom"
    robot: str = "solo12"
    gait: GaitParams = field(default_factory=GaitParams)
    cost: CostWeights = field(default_factory=CostWeights)
    constraints: ConstraintParams = field(default_factory=ConstraintParams)
    scp: ScpSettings = field(default_factory=ScpSettings)
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = {
            "name": self.name,
            "robot": self.robot,
            "gait": dataclasses.asdict(self.gait),
            "cost": dataclasses.asdict(self.cost),
            "constraints": dataclasses.asdict(self.constraints),
            "scp": dataclasses.asdict(self.scp),
        }
        out.update({k: _plain(v) for k, v in self.extra.items()})
        return _plain(out)


#: Sections validated by other modules (registered there, so this module stays light).
_EXTRA_SECTIONS = ("uncertainty", "wholebody", "simulation")
_SECTIONS = ("name", "robot", "gait", "cost", "constraints", "scp", *_EXTRA_SECTIONS)


def _plain(obj: Any) -> Any:
    """Nested tuples / numpy values -> YAML/JSON-friendly lists and floats."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _plain(dataclasses.asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return obj


def config_from_dict(data: Mapping[str, Any], name: str = "custom") -> PlannerConfig:
    """Validate a parsed YAML mapping into a :class:`PlannerConfig`."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"a config must be a mapping of sections, got {type(data).__name__}")
    unknown = sorted(set(data) - set(_SECTIONS))
    if unknown:
        raise ConfigError(
            f"unknown config section(s): {', '.join(map(str, unknown))}; "
            f"valid sections: {', '.join(_SECTIONS)}"
        )
    robot = data.get("robot", "solo12")
    if not isinstance(robot, str) or not robot:
        raise ConfigError(f"robot must be an example-robot-data name, got {robot!r}")
    extra = {k: data[k] for k in _EXTRA_SECTIONS if k in data and data[k] is not None}
    for key, value in extra.items():
        if not isinstance(value, Mapping):
            raise ConfigError(f"section '{key}' must be a mapping, got {type(value).__name__}")
    return PlannerConfig(
        name=str(data.get("name", name)),
        robot=robot,
        gait=build_section(GaitParams, data.get("gait"), "gait"),
        cost=build_section(CostWeights, data.get("cost"), "cost"),
        constraints=build_section(ConstraintParams, data.get("constraints"), "constraints"),
        scp=ScpSettings.from_dict(data.get("scp")),
        extra=extra,
    )


def shipped_configs() -> list[str]:
    """Names of the configs shipped with the package."""
    root = resources.files("robust_centroidal") / "configs"
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def read_yaml(path: str | Path) -> Any:
    try:
        with open(path) as fh:
            return yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None


def load_config(name_or_path: str | Path) -> PlannerConfig:
    """Load a shipped config by name (``solo12_trot``) or any YAML file by path."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError(f"config file {path} does not exist")
        data = read_yaml(path)
        return config_from_dict(data or {}, name=path.stem)
    root = resources.files("robust_centroidal") / "configs"
    candidate = root / f"{text}.yaml"
    if not candidate.is_file():
        raise ConfigError(
            f"unknown config {text!r}: give a YAML path or one of {', '.join(shipped_configs())}"
        )
    with candidate.open() as fh:
        data = yaml.safe_load(fh)
    return config_from_dict(data or {}, name=text)


def dump_yaml(data: Mapping[str, Any], path: str | Path) -> None:
    with open(path, "w") as fh:
        yaml.safe_dump(_plain(data), fh, sort_keys=False)
