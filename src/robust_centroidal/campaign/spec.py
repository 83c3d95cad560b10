"""Campaign specs: which gaits x planners x scenarios x trials a Monte Carlo study runs (§4.1).

A spec is a YAML mapping, validated here into a frozen :class:`CampaignSpec` before any work
starts::

    name: paper                        # campaign name, the key of its rows in the store
    gaits: [solo12_trot, solo12_bound] # planner config names or YAML paths (relative: to the spec)
    planners:                          # 'nominal', 'stochastic', or a mapping:
      - nominal
      - stochastic
      - {name: cautious, mode: stochastic, overrides: {uncertainty: {friction_risk: 0.05}}}
    scenarios: [flat, debris]          # paper scenarios (robust_centroidal.sim.scenario)
    trials: 100                        # trials per (gait, planner, scenario) cell
    seed: 2022                         # base seed of the trial seeds
    simulation: {extra_time: 0.5}      # ScenarioConfig overrides, for every scenario, or per
                                       # scenario under its name: {debris: {debris_count: 60}}
    batch_size: null                   # trials per task (null: about 1 s of work per task)
    workers: null                      # worker processes (null: os.cpu_count())

Trial ``i`` gets the seed :func:`trial_seed` ``(seed, i)`` in every cell, so the nominal and the
stochastic plan, and the flat and the debris scenario of a gait, meet the same push in trial
``i`` (common random numbers, see :mod:`robust_centroidal.sim.disturbance`).
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..config import PlannerConfig, config_from_dict, load_config, plain, read_yaml
from ..errors import ConfigError, RobustCentroidalError
from ..sim.scenario import SCENARIO_NAMES, ScenarioConfig, check_overrides, with_overrides
from ..validation import (
    Choice,
    Integer,
    OrNone,
    Section,
    check_keys,
    check_mapping,
    setting,
)

PLANNER_MODES = ("nominal", "stochastic")
SPEC_KEYS = (
    "name",
    "gaits",
    "planners",
    "scenarios",
    "trials",
    "seed",
    "simulation",
    "batch_size",
    "workers",
)
PLANNER_KEYS = ("name", "mode", "overrides")
#: Names used in file paths and database keys: letters, digits, ``_ . -``.
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
MAX_WORKERS = 4096
MAX_BATCH = 10_000


class CampaignError(RobustCentroidalError, RuntimeError):
    """A campaign cannot run as asked (existing results without resume, missing store...)."""


def trial_seed(base_seed: int, index: int) -> int:
    """Seed of trial ``index``: a function of (base seed, trial index) only (32-bit, >= 0)."""
    return int(np.random.SeedSequence([int(base_seed), int(index)]).generate_state(1)[0])


@dataclass(frozen=True)
class PlannerSpec:
    """One planner of a campaign: a label, the SCP mode and config overrides (deep-merged)."""

    name: str
    mode: str
    overrides: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "mode": self.mode, "overrides": plain(self.overrides)}


@dataclass(frozen=True)
class GaitSpec:
    """One gait of a campaign: its label (the config name), where it came from, its config."""

    name: str
    source: str
    config: PlannerConfig

    @property
    def gait_type(self) -> str:
        return self.config.gait.type


def _check_name(field_name: str, value: Any) -> str:
    if not isinstance(value, str) or not _NAME_RE.match(value):
        raise ConfigError(
            f"{field_name} must be a name of letters, digits, '_', '.' or '-', got {value!r}"
        )
    return value


def _check_list(field_name: str, value: Any) -> list[Any]:
    if isinstance(value, str) or not isinstance(value, list | tuple) or not value:
        raise ConfigError(f"{field_name} must be a non-empty list, got {value!r}")
    return list(value)


def _check_unique(field_name: str, names: list[str]) -> None:
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise ConfigError(f"{field_name} has the name {name!r} twice: names must be unique")
        seen.add(name)


def _scenario_names(field_name: str, value: Any) -> tuple[str, ...]:
    names = _check_list(field_name, value)
    for i, name in enumerate(names):
        Choice(SCENARIO_NAMES)(f"{field_name}[{i}]", name)
    _check_unique(field_name, names)
    return tuple(names)


@dataclass(frozen=True)
class CampaignSpec(Section):
    """A validated campaign (see the module docstring for the fields).

    On construction every field is checked, and every planner config (overrides applied) and
    every scenario (simulation overrides applied) is built once, so that a bad value fails
    before any work starts.
    """

    section = "campaign"

    name: str = setting(rule=_check_name)
    gaits: tuple[GaitSpec, ...] = setting(rule=lambda n, v: tuple(_check_list(n, v)))
    planners: tuple[PlannerSpec, ...] = setting(rule=lambda n, v: tuple(_check_list(n, v)))
    scenarios: tuple[str, ...] = setting(SCENARIO_NAMES, _scenario_names)
    trials: int = setting(100, Integer(1))
    seed: int = setting(0, Integer(0, 2**63 - 1))
    simulation: Mapping[str, Any] = setting(
        rule=lambda n, v: plain(check_mapping(n, v)), factory=dict
    )
    batch_size: int | None = setting(None, OrNone(Integer(1, MAX_BATCH)))
    workers: int | None = setting(None, OrNone(Integer(1, MAX_WORKERS)))

    def check(self) -> None:
        _check_unique("campaign.gaits", [g.name for g in self.gaits])
        _check_unique("campaign.planners", [p.name for p in self.planners])
        for gait in self.gaits:
            check_overrides(
                gait.gait_type, self.simulation, "campaign.simulation", gait.config.robot
            )
            for planner in self.planners:
                self.planner_config(gait, planner)

    def planner_config(self, gait: GaitSpec, planner: PlannerSpec) -> PlannerConfig:
        """The gait's config with the planner's overrides applied."""
        return apply_overrides(gait.config, planner.overrides, f"planner {planner.name!r}")

    def scenario(self, gait: GaitSpec, name: str) -> ScenarioConfig:
        """The paper scenario ``name`` for the gait and its robot (Solo12's numbers scaled to
        it, :func:`~robust_centroidal.sim.scenario.scenario_for`), with the spec's simulation
        overrides."""
        return with_overrides(
            gait.gait_type, name, self.simulation, "campaign.simulation", gait.config.robot
        )

    def cells(self) -> list[tuple[GaitSpec, PlannerSpec, str]]:
        """Every (gait, planner, scenario) combination, in spec order."""
        return [(g, p, s) for g in self.gaits for p in self.planners for s in self.scenarios]

    def with_gaits(self, sources: list[str] | tuple[str, ...] | None) -> CampaignSpec:
        """Copy with other gaits (planner config names or paths; ``None``: unchanged), e.g. the
        paper's study on another robot: ``["anymal_trot", "anymal_bound"]``."""
        if sources is None:
            return self
        return dataclasses.replace(self, gaits=_parse_gaits(list(sources), None))

    def with_trials(self, trials: int | None) -> CampaignSpec:
        """Copy with another trial count per cell (``None``: unchanged)."""
        if trials is None:
            return self
        return dataclasses.replace(self, trials=trials)

    def fingerprint(self) -> dict[str, Any]:
        """What identifies the campaign's results: everything but trials, batches and workers."""
        data = self.to_dict()
        for key in ("trials", "batch_size", "workers", "gaits"):
            data.pop(key)
        return data

    def to_dict(self) -> dict[str, Any]:
        """JSON-serializable form (stored in the ``campaigns`` table)."""
        return {
            "name": self.name,
            "gaits": [g.source for g in self.gaits],
            "gait_names": [g.name for g in self.gaits],
            "planners": [p.to_dict() for p in self.planners],
            "scenarios": list(self.scenarios),
            "trials": self.trials,
            "seed": self.seed,
            "simulation": plain(self.simulation),
            "batch_size": self.batch_size,
            "workers": self.workers,
        }


def deep_merge(base: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` merged in, recursively for nested mappings."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def apply_overrides(
    config: PlannerConfig, overrides: Mapping[str, Any], where: str
) -> PlannerConfig:
    """Validate ``config`` with ``overrides`` deep-merged; errors name ``where``."""
    if not overrides:
        return config
    try:
        return config_from_dict(deep_merge(config.to_dict(), overrides), name=config.name)
    except ConfigError as exc:
        raise ConfigError(f"campaign.planners: {where} overrides: {exc}") from None


def _resolve_source(source: str, base_dir: Path | None) -> str:
    """A relative YAML path is taken relative to the spec file when it exists there."""
    path = Path(source)
    is_path = path.suffix in (".yaml", ".yml") or len(path.parts) > 1
    if is_path and not path.is_absolute() and base_dir is not None:
        candidate = base_dir / path
        if candidate.exists():
            return str(candidate)
    return source


def _parse_gaits(value: Any, base_dir: Path | None) -> tuple[GaitSpec, ...]:
    gaits = []
    for i, source in enumerate(_check_list("campaign.gaits", value)):
        where = f"campaign.gaits[{i}]"
        if not isinstance(source, str) or not source:
            raise ConfigError(f"{where} must be a planner config name or path, got {source!r}")
        try:
            config = load_config(_resolve_source(source, base_dir))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        _check_name(f"{where} (config name)", config.name)
        gaits.append(GaitSpec(name=config.name, source=source, config=config))
    return tuple(gaits)


def _parse_planner(i: int, item: Any) -> PlannerSpec:
    where = f"campaign.planners[{i}]"
    if isinstance(item, str):
        item = {"name": item, "mode": item}
    if not isinstance(item, Mapping):
        raise ConfigError(
            f"{where} must be one of {', '.join(PLANNER_MODES)} or a mapping with keys "
            f"{', '.join(PLANNER_KEYS)}, got {item!r}"
        )
    check_keys(item, PLANNER_KEYS, where)
    mode = Choice(PLANNER_MODES)(f"{where}.mode", item.get("mode", item.get("name")))
    name = _check_name(f"{where}.name", item.get("name", mode))
    overrides = check_mapping(f"{where}.overrides", item.get("overrides") or {})
    return PlannerSpec(name=name, mode=mode, overrides=dict(overrides))


def _parse_planners(value: Any) -> tuple[PlannerSpec, ...]:
    items = _check_list("campaign.planners", value)
    return tuple(_parse_planner(i, p) for i, p in enumerate(items))


def spec_from_dict(data: Any, base_dir: str | Path | None = None) -> CampaignSpec:
    """Validate a parsed spec mapping; relative gait paths are looked up in ``base_dir`` first.

    Raises:
        ConfigError: a missing or bad field, naming it and its allowed values.
    """
    check_mapping("a campaign spec", data)
    check_keys(data, SPEC_KEYS, "campaign")
    for key in ("name", "gaits", "planners"):
        if key not in data:
            raise ConfigError(f"campaign.{key} is required")
    base = Path(base_dir) if base_dir is not None else None
    return CampaignSpec(
        name=data["name"],
        gaits=_parse_gaits(data["gaits"], base),
        planners=_parse_planners(data["planners"]),
        scenarios=data.get("scenarios", SCENARIO_NAMES),
        trials=data.get("trials", 100),
        seed=data.get("seed", 0),
        simulation=data.get("simulation") or {},
        batch_size=data.get("batch_size"),
        workers=data.get("workers"),
    )


def shipped_campaigns() -> list[str]:
    """Names of the campaign specs shipped with the package."""
    root = resources.files("robust_centroidal") / "configs" / "campaigns"
    if not root.is_dir():
        return []
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".yaml"))


def load_campaign_spec(path_or_name: str | Path | Mapping[str, Any] | CampaignSpec) -> CampaignSpec:
    """Load and validate a campaign spec: a YAML path, a shipped name (``paper``) or a mapping.

    Raises:
        ConfigError: unknown name, missing file, invalid YAML or a bad field.
    """
    if isinstance(path_or_name, CampaignSpec):
        return path_or_name
    if isinstance(path_or_name, Mapping):
        return spec_from_dict(path_or_name)
    text = str(path_or_name)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError(f"campaign spec {path} does not exist")
        return spec_from_dict(read_yaml(path) or {}, base_dir=path.parent)
    candidate = resources.files("robust_centroidal") / "configs" / "campaigns" / f"{text}.yaml"
    if not candidate.is_file():
        raise ConfigError(
            f"unknown campaign spec {text!r}: give a YAML path or one of "
            f"{', '.join(shipped_campaigns()) or '(none shipped)'}"
        )
    with resources.as_file(candidate) as real:
        return spec_from_dict(read_yaml(real) or {})
