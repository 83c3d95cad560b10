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
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..config import PlannerConfig, check_int, config_from_dict, load_config, read_yaml
from ..errors import ConfigError, RobustCentroidalError
from ..sim.scenario import SCENARIO_NAMES, ScenarioConfig, scenario_for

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
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "mode": self.mode, "overrides": _plain(self.overrides)}


@dataclass(frozen=True)
class GaitSpec:
    """One gait of a campaign: its label (the config name), where it came from, its config."""

    name: str
    source: str
    config: PlannerConfig

    @property
    def gait_type(self) -> str:
        return self.config.gait.type


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign (see the module docstring for the fields)."""

    name: str
    gaits: tuple[GaitSpec, ...]
    planners: tuple[PlannerSpec, ...]
    scenarios: tuple[str, ...] = ("flat", "debris")
    trials: int = 100
    seed: int = 0
    simulation: Mapping[str, Any] = field(default_factory=dict)
    batch_size: int | None = None
    workers: int | None = None

    def planner_config(self, gait: GaitSpec, planner: PlannerSpec) -> PlannerConfig:
        """The gait's config with the planner's overrides applied."""
        return apply_overrides(gait.config, planner.overrides, f"planner {planner.name!r}")

    def scenario(self, gait: GaitSpec, name: str) -> ScenarioConfig:
        """The paper scenario ``name`` for the gait, with the spec's simulation overrides."""
        return build_scenario(gait.gait_type, name, self.simulation)

    def cells(self) -> list[tuple[GaitSpec, PlannerSpec, str]]:
        """Every (gait, planner, scenario) combination, in spec order."""
        return [(g, p, s) for g in self.gaits for p in self.planners for s in self.scenarios]

    def with_trials(self, trials: int | None) -> CampaignSpec:
        """Copy with another trial count per cell (``None``: unchanged)."""
        if trials is None:
            return self
        return dataclasses.replace(self, trials=check_int("campaign.trials", trials, 1))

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
            "simulation": _plain(self.simulation),
            "batch_size": self.batch_size,
            "workers": self.workers,
        }


def _plain(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj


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


def build_scenario(gait_type: str, name: str, simulation: Mapping[str, Any]) -> ScenarioConfig:
    """Paper scenario ``name`` of a gait type with the common and per-scenario overrides."""
    common = {k: v for k, v in simulation.items() if k not in SCENARIO_NAMES}
    changes = {**common, **dict(simulation.get(name) or {})}
    try:
        return scenario_for(gait_type, name).with_(**changes)
    except ConfigError as exc:
        raise ConfigError(f"campaign.simulation: {exc}") from None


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
    _check_unique("campaign.gaits", [g.name for g in gaits])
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
    unknown = sorted(set(map(str, item)) - set(PLANNER_KEYS))
    if unknown:
        raise ConfigError(
            f"unknown key(s) in {where}: {', '.join(unknown)}; "
            f"valid keys: {', '.join(PLANNER_KEYS)}"
        )
    mode = item.get("mode", item.get("name"))
    if mode not in PLANNER_MODES:
        raise ConfigError(f"{where}.mode must be one of {', '.join(PLANNER_MODES)}, got {mode!r}")
    name = _check_name(f"{where}.name", item.get("name", mode))
    overrides = item.get("overrides") or {}
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{where}.overrides must be a mapping of config sections")
    return PlannerSpec(name=name, mode=mode, overrides=dict(overrides))


def _parse_planners(value: Any) -> tuple[PlannerSpec, ...]:
    planners = [_parse_planner(i, p) for i, p in enumerate(_check_list("campaign.planners", value))]
    _check_unique("campaign.planners", [p.name for p in planners])
    return tuple(planners)


def _parse_scenarios(value: Any) -> tuple[str, ...]:
    names = _check_list("campaign.scenarios", value)
    for i, name in enumerate(names):
        if name not in SCENARIO_NAMES:
            raise ConfigError(
                f"campaign.scenarios[{i}] must be one of {', '.join(SCENARIO_NAMES)}, got {name!r}"
            )
    _check_unique("campaign.scenarios", names)
    return tuple(names)


def _parse_simulation(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"campaign.simulation must be a mapping, got {type(value).__name__}")
    fields = [f.name for f in dataclasses.fields(ScenarioConfig) if f.name != "name"]
    valid = (*fields, *SCENARIO_NAMES)
    for key, sub in value.items():
        if key in SCENARIO_NAMES:
            if not isinstance(sub, Mapping):
                raise ConfigError(f"campaign.simulation.{key} must be a mapping of scenario fields")
            bad = [f"{key}.{k}" for k in sub if k not in fields]
        else:
            bad = [] if key in fields else [str(key)]
        if bad:
            raise ConfigError(
                f"unknown key(s) in campaign.simulation: {', '.join(bad)}; "
                f"valid keys: {', '.join(valid)}"
            )
    return _plain(value)


def _optional_int(field_name: str, value: Any, hi: int) -> int | None:
    return None if value is None else check_int(field_name, value, 1, hi)


def spec_from_dict(data: Any, base_dir: str | Path | None = None) -> CampaignSpec:
    """Validate a parsed spec mapping; relative gait paths are looked up in ``base_dir`` first.

    Raises:
        ConfigError: a missing or bad field, naming it and its allowed values.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"a campaign spec must be a mapping, got {type(data).__name__}")
    unknown = sorted(set(map(str, data)) - set(SPEC_KEYS))
    if unknown:
        raise ConfigError(
            f"unknown campaign key(s): {', '.join(unknown)}; valid keys: {', '.join(SPEC_KEYS)}"
        )
    for key in ("name", "gaits", "planners"):
        if key not in data:
            raise ConfigError(f"campaign.{key} is required")
    base = Path(base_dir) if base_dir is not None else None
    spec = CampaignSpec(
        name=_check_name("campaign.name", data["name"]),
        gaits=_parse_gaits(data["gaits"], base),
        planners=_parse_planners(data["planners"]),
        scenarios=_parse_scenarios(data.get("scenarios", list(SCENARIO_NAMES))),
        trials=check_int("campaign.trials", data.get("trials", 100), 1),
        seed=check_int("campaign.seed", data.get("seed", 0), 0, 2**63 - 1),
        simulation=_parse_simulation(data.get("simulation")),
        batch_size=_optional_int("campaign.batch_size", data.get("batch_size"), MAX_BATCH),
        workers=_optional_int("campaign.workers", data.get("workers"), MAX_WORKERS),
    )
    _check_derived(spec)
    return spec


def _check_derived(spec: CampaignSpec) -> None:
    """Build every planner config and scenario once, so that a bad override fails now."""
    for gait in spec.gaits:
        for planner in spec.planners:
            spec.planner_config(gait, planner)
        for name in spec.scenarios:
            spec.scenario(gait, name)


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
