"""The planner configuration: typed, frozen, validated; read from and written to YAML files.

A planner config has the sections ``robot`` (an example-robot-data name), ``gait``, ``cost``
(paper Table 2), ``constraints``, ``scp``, ``uncertainty`` (stochastic mode) and ``wholebody``
(paper Table 1). Shipped configs live in ``robust_centroidal/configs/*.yaml`` and load by name
(``solo12_trot``) or by path. Every value of every section is checked on construction, by the
field rules of :mod:`robust_centroidal.validation`; a bad value raises
:class:`~robust_centroidal.errors.ConfigError` naming the field and its allowed range.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from ..contact.gaits import GaitParams
from ..errors import ConfigError
from ..qp import QpSettings
from ..validation import (
    Integer,
    Nested,
    Number,
    Section,
    Vector,
    check_int,
    check_keys,
    check_mapping,
    check_range,
    coerce_number,
    setting,
)
from .scenario import check_overrides
from .uncertainty import UncertaintyParams
from .wholebody import WholeBodyOptions, WholeBodyWeights

__all__ = [
    "ConstraintParams",
    "CostWeights",
    "PlannerConfig",
    "ScpSettings",
    "check_int",
    "check_range",
    "coerce_number",
    "config_from_dict",
    "load_config",
    "plain",
]

_WEIGHT = Number(0.0)


@dataclass(frozen=True)
class CostWeights(Section):
    """Centroidal SCP cost weights (paper Table 2); each a quadratic weight per knot, >= 0."""

    section = "cost"

    com: float = setting(1e4, _WEIGHT)
    linear_momentum: float = setting(1e3, _WEIGHT)
    angular_momentum: float = setting(1e5, _WEIGHT)
    force_x: float = setting(1e2, _WEIGHT)
    force_y: float = setting(1e0, _WEIGHT)
    force_z: float = setting(1e1, _WEIGHT)


@dataclass(frozen=True)
class ConstraintParams(Section):
    """Friction coefficient (5c-5d) and CoM reachability box (5e).

    Reachability: for every foot in contact at knot k and each axis a = x, y, z,
    ``|c_k,a - p_i,a| <= hip_offset_a + reach_a * leg_length``: the CoM stays in a box around
    each stance foot as wide as the hip's offset from the CoM plus ``reach_a`` leg lengths.
    """

    section = "constraints"

    mu: float = setting(0.5, Number(0.0, lo_open=True))
    reach: tuple[float, float, float] = setting(
        (1.0, 1.0, 1.0), Vector(3, Number(0.0, 10.0, lo_open=True), ("x", "y", "z"))
    )


_POSITIVE = Number(0.0, lo_open=True)
_TOLERANCE = Number(0.0, 1.0, lo_open=True)


@dataclass(frozen=True)
class ScpSettings(Section):
    """Sequential convex programming settings (paper §3.4).

    The trust region is an L1 penalty of weight ``trust_weight`` (Table 2: 1e2) on the excess of
    ``|kappa - kappa^j|`` over ``trust_radius`` (15, 16g). A step is accepted when the ratio of
    actual to predicted merit decrease exceeds ``ratio_accept``; the radius grows by
    ``radius_grow`` when it exceeds ``ratio_good`` (in ``[ratio_accept, 1]``) and shrinks by
    ``radius_shrink`` on rejection. Converged: dynamics defect <= ``defect_tol``, summed
    violation of the friction and reachability rows (with their back-offs) <= ``constraint_tol``
    (N and m), and relative predicted decrease <= ``cost_tol``.
    """

    section = "scp"

    max_iterations: int = setting(30, Integer(1, 10000))
    defect_tol: float = setting(1e-9, _TOLERANCE)
    cost_tol: float = setting(1e-6, _TOLERANCE)
    constraint_tol: float = setting(1e-6, _TOLERANCE)
    trust_radius: float = setting(0.05, _POSITIVE)
    trust_weight: float = setting(1e2, _POSITIVE)
    ratio_accept: float = setting(0.1, Number(0.0, 1.0, hi_open=True))
    ratio_good: float = setting(0.75, Number(0.0, 1.0))
    radius_grow: float = setting(2.0, Number(1.0))
    radius_shrink: float = setting(0.5, Number(0.0, 1.0, lo_open=True, hi_open=True))
    min_radius: float = setting(1e-8, _POSITIVE)
    qp: QpSettings = setting(QpSettings(), Nested(QpSettings))

    def check(self) -> None:
        check_range("scp.ratio_good", self.ratio_good, self.ratio_accept, 1.0)


#: The optional sections: kept as written (they are part of the config's identity,
#: :meth:`PlannerConfig.to_dict`) and read through the config's typed attributes.
OPTIONAL_SECTIONS = ("uncertainty", "wholebody", "simulation")
_SECTIONS = ("name", "robot", "gait", "cost", "constraints", "scp", *OPTIONAL_SECTIONS)
#: The planner modes: deterministic SCP (Problem 1) and stochastic SCP (Problems 2-4).
PLANNER_MODES = ("nominal", "stochastic")


def _robot_name(name: str, value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{name} must be an example-robot-data name, got {value!r}")
    return value


@dataclass(frozen=True)
class PlannerConfig(Section):
    """A whole planner configuration (one YAML file).

    ``sections`` holds the optional sections ``uncertainty``, ``wholebody`` and ``simulation``
    as written, so that a config saved and read back (and its hash) is the one the user wrote;
    they are validated on construction and read through the typed attributes:

    * ``uncertainty``: :class:`~robust_centroidal.config.uncertainty.UncertaintyParams`
      (defaults where the section is missing);
    * ``wholebody``: :class:`~robust_centroidal.config.wholebody.WholeBodyOptions`, its weights
      not given the Table 1 column of the gait;
    * ``simulation``: scenario overrides (checked against the paper scenarios of the gait,
      :func:`~robust_centroidal.config.scenario.check_overrides`).
    """

    name: str = setting("custom", lambda _, value: str(value))
    robot: str = setting("solo12", _robot_name)
    gait: GaitParams = setting(GaitParams(), Nested(GaitParams))
    cost: CostWeights = setting(CostWeights(), Nested(CostWeights))
    constraints: ConstraintParams = setting(ConstraintParams(), Nested(ConstraintParams))
    scp: ScpSettings = setting(ScpSettings(), Nested(ScpSettings))
    sections: Mapping[str, Any] = field(default_factory=dict)
    uncertainty: UncertaintyParams = field(init=False, repr=False, compare=False)
    wholebody: WholeBodyOptions = field(init=False, repr=False, compare=False)
    simulation: Mapping[str, Any] = field(init=False, repr=False, compare=False)

    def check(self) -> None:
        check_keys(self.sections, OPTIONAL_SECTIONS, "config", kind="section")
        for key, value in self.sections.items():
            check_mapping(key, value)
        base = WholeBodyOptions(weights=WholeBodyWeights.for_gait(self.gait.type))
        wholebody = WholeBodyOptions.from_dict(self.sections.get("wholebody") or {}, base=base)
        simulation = check_overrides(
            self.gait.type, self.sections.get("simulation") or {}, "simulation"
        )
        object.__setattr__(
            self, "uncertainty", UncertaintyParams.from_dict(self.sections.get("uncertainty"))
        )
        object.__setattr__(self, "wholebody", wholebody)
        object.__setattr__(self, "simulation", MappingProxyType(simulation))

    def to_dict(self) -> dict[str, Any]:
        out = {
            "name": self.name,
            "robot": self.robot,
            "gait": _without_late_defaults(self.gait),
            "cost": dataclasses.asdict(self.cost),
            "constraints": dataclasses.asdict(self.constraints),
            "scp": dataclasses.asdict(self.scp),
        }
        out.update({k: plain(v) for k, v in self.sections.items()})
        return plain(out)


def _without_late_defaults(section: Any) -> dict[str, Any]:
    """``section`` as a dict without the fields of its ``LATE_FIELDS`` that hold their default:
    fields added after plans were stored, whose default is the earlier behaviour, so that the
    config hashes of earlier databases (and their stored plans) stay valid."""
    out = dataclasses.asdict(section)
    defaults = {f.name: f.default for f in dataclasses.fields(section)}
    for name in getattr(type(section), "LATE_FIELDS", ()):
        if out[name] == defaults[name]:
            del out[name]
    return out


def plain(obj: Any) -> Any:
    """Nested tuples / numpy values -> YAML/JSON-friendly lists and floats."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return plain(dataclasses.asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return obj


def config_from_dict(data: Mapping[str, Any], name: str = "custom") -> PlannerConfig:
    """Validate a parsed YAML mapping into a :class:`PlannerConfig` (every section)."""
    check_mapping("a config", data)
    check_keys(data, _SECTIONS, "config", kind="section")
    sections = {k: data[k] for k in OPTIONAL_SECTIONS if data.get(k) is not None}
    return PlannerConfig(
        name=data.get("name", name),
        robot=data.get("robot", "solo12"),
        gait=data.get("gait"),
        cost=data.get("cost"),
        constraints=data.get("constraints"),
        scp=data.get("scp"),
        sections=sections,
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


def read_config_data(name_or_path: str | Path) -> tuple[Any, str]:
    """The parsed YAML of a shipped config (by name) or of a YAML file, and its default name
    (the shipped name or the file's stem); not validated."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError(f"config file {path} does not exist")
        return read_yaml(path), path.stem
    root = resources.files("robust_centroidal") / "configs"
    candidate = root / f"{text}.yaml"
    if not candidate.is_file():
        raise ConfigError(
            f"unknown config {text!r}: give a YAML path or one of {', '.join(shipped_configs())}"
        )
    with candidate.open() as fh:
        return yaml.safe_load(fh), text


def load_config(name_or_path: str | Path) -> PlannerConfig:
    """Load a shipped config by name (``solo12_trot``) or any YAML file by path."""
    data, name = read_config_data(name_or_path)
    return config_from_dict(data or {}, name=name)


def dump_yaml(data: Mapping[str, Any], path: str | Path) -> None:
    with open(path, "w") as fh:
        yaml.safe_dump(plain(data), fh, sort_keys=False)
