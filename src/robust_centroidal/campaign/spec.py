"""Campaign specs: which gaits x planners x controllers x scenarios (x sweep points) x trials a
Monte Carlo study runs (§4.1).

A spec is a YAML mapping, validated here into a frozen :class:`CampaignSpec` before any work
starts::

    name: paper                        # campaign name, the key of its rows in the store
    gaits: [solo12_trot, solo12_bound] # planner config names or YAML paths (relative: to the spec)
    planners:                          # 'nominal', 'stochastic', or a mapping:
      - nominal
      - stochastic
      - {name: cautious, mode: stochastic, overrides: {uncertainty: {friction_risk: 0.05}}}
    controllers:                       # 'pd', 'wbc', 'mpc', or a mapping (default [pd]):
      - pd
      - wbc
      - {name: smpc, controller: mpc, options: {mode: stochastic}, planners: [stochastic]}
    scenarios: [flat, debris]          # paper scenarios (robust_centroidal.sim.scenario)
    engines: [pybullet, mujoco]        # physics engines (default: the simulation section's
                                       # engine, pybullet unless it names one)
    sweep:                             # optional: dotted field -> values (campaign.sweep), or a
      simulation.push_sigma: [0, 15]   # list of such groups; product of the lists by default
    sweep_mode: product                # product | zip
    trials: 100                        # trials per (gait, planner, controller, scenario, point)
    seed: 2022                         # base seed of the trial seeds
    simulation: {extra_time: 0.5}      # ScenarioConfig overrides, for every scenario, or per
                                       # scenario under its name: {debris: {debris_count: 60}}
    batch_size: null                   # trials per task (null: about 1 s of work per task)
    workers: null                      # worker processes (null: os.cpu_count())

Trial ``i`` gets the seed :func:`trial_seed` ``(seed, i)`` in every cell, so the nominal and the
stochastic plan, every controller, the flat and the debris scenario of a gait, every sweep
point and every engine meet the same push draws in trial ``i`` (common random numbers, see
:mod:`robust_centroidal.sim.disturbance`).

A controller arm's options are those of :func:`robust_centroidal.control.make_controller` (a bad
one fails when the spec loads); its optional ``planners`` pair it with those planners only (by
default every planner runs under every controller). A sweep point changes the planner configs
(a nominal planner ignores the ``uncertainty`` section), the scenarios and the controller options
it names (:mod:`.sweep`); a plan is made once per distinct planner config.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..config.field_paths import (
    CONTROLLER,
    PLANNER,
    SIMULATION,
    apply_planner_overrides,
    deep_merge,
    parse_path,
)
from ..config.planner import PLANNER_MODES, PlannerConfig, load_config, plain, read_yaml
from ..config.scenario import DEFAULT_ENGINE, ENGINE_NAMES, SCENARIO_NAMES, ScenarioConfig
from ..errors import ConfigError, RobustCentroidalError
from ..sim.scenario import check_overrides, with_overrides
from ..validation import (
    Choice,
    Integer,
    OrNone,
    Section,
    check_keys,
    check_mapping,
    setting,
)
from .sweep import NO_POINT, SWEEP_MODES, SweepGroup, SweepPoint, parse_sweep, points_for

__all__ = [
    "CampaignCell",
    "CampaignError",
    "CampaignSpec",
    "ControllerArm",
    "GaitSpec",
    "PlannerSpec",
    "deep_merge",
    "load_campaign_spec",
    "shipped_campaigns",
    "spec_from_dict",
    "trial_seed",
]

SPEC_KEYS = (
    "name",
    "gaits",
    "planners",
    "controllers",
    "scenarios",
    "engines",
    "sweep",
    "sweep_mode",
    "trials",
    "seed",
    "simulation",
    "batch_size",
    "workers",
)
PLANNER_KEYS = ("name", "mode", "overrides")
CONTROLLER_KEYS = ("name", "controller", "options", "planners")
#: The controller of specs without a controller axis (the paper's joint PD, eq. 19).
DEFAULT_CONTROLLER = "pd"
#: Spec keys a ``--set KEY=VALUE`` may change directly (the others take dotted paths).
#: ``gaits`` takes planner config names or paths (as ``reproduce --gaits``), ``scenarios`` names.
SETTABLE_KEYS = (
    "name", "trials", "seed", "batch_size", "workers", "engines", "scenarios", "gaits"
)  # fmt: skip
#: What specs stored before a key existed meant by it (resume compares specs).
FINGERPRINT_DEFAULTS: dict[str, Any] = {
    "controllers": [{"name": "pd", "controller": "pd", "options": {}}],
    "sweep": [],
    "sweep_mode": "product",
    "engines": [DEFAULT_ENGINE],
}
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
class ControllerArm:
    """One controller of a campaign: its label (the store's ``controller`` column), which
    controller (``pd``, ``wbc``, ``mpc``), its options (:func:`~robust_centroidal.control.
    make_controller`) and the planners it runs with (None: every planner)."""

    name: str
    controller: str = DEFAULT_CONTROLLER
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    planners: tuple[str, ...] | None = None

    def pairs_with(self, planner: str) -> bool:
        return self.planners is None or planner in self.planners

    def with_options(self, options: Mapping[str, Any]) -> ControllerArm:
        """Copy with some options changed (a sweep point's)."""
        if not options:
            return self
        return dataclasses.replace(self, options={**self.options, **options})

    def build(self, scenario: ScenarioConfig) -> Any:
        """The :class:`~robust_centroidal.control.ControllerSpec` for a scenario (``pd`` takes
        the scenario's joint gains).

        Raises:
            ConfigError: an unknown controller or option, or an option out of range.
        """
        from ..control import make_controller

        return make_controller(self.controller, dict(self.options), kp=scenario.kp, kd=scenario.kd)

    def to_dict(self) -> dict[str, Any]:
        out = {"name": self.name, "controller": self.controller, "options": plain(self.options)}
        if self.planners is not None:
            out["planners"] = list(self.planners)
        return out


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
class CampaignCell:
    """One cell of a campaign: trials ``0 .. trials-1`` of (gait, planner, controller, scenario)
    at a sweep point (:data:`~.sweep.NO_POINT` without a sweep) in a physics engine.
    ``controller`` carries the point's options."""

    gait: GaitSpec
    planner: PlannerSpec
    controller: ControllerArm
    scenario: str
    point: SweepPoint = NO_POINT
    engine: str = DEFAULT_ENGINE

    @property
    def key(self) -> tuple[str, str, str, str, str, str]:
        """(gait, planner, controller, scenario, point key, engine): the cell's rows in the
        store."""
        return (
            self.gait.name,
            self.planner.name,
            self.controller.name,
            self.scenario,
            self.point.key,
            self.engine,
        )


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


def _names_of(allowed: tuple[str, ...]) -> Callable[[str, Any], tuple[str, ...]]:
    """Checker of a list of distinct names, each one of ``allowed``."""

    def check(field_name: str, value: Any) -> tuple[str, ...]:
        names = _check_list(field_name, value)
        for i, name in enumerate(names):
            Choice(allowed)(f"{field_name}[{i}]", name)
        _check_unique(field_name, names)
        return tuple(names)

    return check


_scenario_names = _names_of(SCENARIO_NAMES)
_engine_names = _names_of(ENGINE_NAMES)


def _check_engine_overrides(simulation: Mapping[str, Any], engines: Any, sweep: Any) -> None:
    """The engine is chosen for the whole campaign: by ``engines`` or by ``simulation.engine``
    (not both), never per scenario or by a sweep."""
    for name in SCENARIO_NAMES:
        if "engine" in (simulation.get(name) or {}):
            raise ConfigError(
                f"campaign.simulation.{name}.engine: the engine is the campaign's, "
                "set campaign.engines (or campaign.simulation.engine)"
            )
    if "engine" in simulation and engines not in (None, (simulation["engine"],)):
        raise ConfigError(
            "campaign.simulation.engine and campaign.engines both choose the engine: set one"
        )
    for group in sweep:
        if "simulation.engine" in (p.text for p in group.fields):
            raise ConfigError(f"{group.where}: sweep the engines with campaign.engines")


def _named(where: str, build: Any) -> Any:
    """``build()``, its ConfigError prefixed with ``where``."""
    try:
        return build()
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


@dataclass(frozen=True)
class CampaignSpec(Section):
    """A validated campaign (see the module docstring for the fields).

    On construction every field is checked, and every planner config (overrides applied),
    every scenario (simulation overrides applied) and every controller is built once, at every
    sweep point, so that a bad value fails before any work starts.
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
    controllers: tuple[ControllerArm, ...] = setting(
        rule=lambda n, v: tuple(_check_list(n, v)), factory=lambda: (ControllerArm("pd"),)
    )
    sweep: tuple[SweepGroup, ...] = setting(rule=lambda n, v: tuple(v), factory=tuple)
    sweep_mode: str = setting("product", Choice(SWEEP_MODES))
    engines: tuple[str, ...] | None = setting(None, OrNone(_engine_names))

    @property
    def engine_names(self) -> tuple[str, ...]:
        """The engines the trials run in: ``engines``, else the simulation section's engine
        (default PyBullet)."""
        if self.engines is not None:
            return self.engines
        return (self.simulation.get("engine", DEFAULT_ENGINE),)

    def check(self) -> None:
        _check_engine_overrides(self.simulation, self.engines, self.sweep)
        _check_unique("campaign.gaits", [g.name for g in self.gaits])
        _check_unique("campaign.planners", [p.name for p in self.planners])
        _check_unique("campaign.controllers", [c.name for c in self.controllers])
        names = tuple(p.name for p in self.planners)
        for i, arm in enumerate(self.controllers):
            for planner in arm.planners or ():
                Choice(names)(f"campaign.controllers[{i}].planners", planner)
        for gait in self.gaits:
            check_overrides(
                gait.gait_type, self.simulation, "campaign.simulation", gait.config.robot
            )
            for planner in self.planners:
                self.planner_config(gait, planner)
            scenario = self.scenario(gait, self.scenarios[0])
            for i, arm in enumerate(self.controllers):
                where = f"campaign.controllers[{i}] ({arm.name})"
                _named(where, lambda a=arm, s=scenario: a.build(s))
        for group in self.sweep:
            self._check_group(group)

    def _check_point(self, point: SweepPoint, gaits: Sequence[GaitSpec]) -> None:
        """Build everything a point changes: configs, scenarios, controllers."""
        for gait in gaits:
            for planner in self.planners:
                self.planner_config(gait, planner, point)
            scenarios = [self.scenario(gait, s, point) for s in SCENARIO_NAMES]
            for arm in self.controllers:
                self.controller_arm(arm, point).build(scenarios[0])

    def _check_group(self, group: SweepGroup) -> None:
        """Each value alone first (the error names its field and index), then every point."""
        gaits = [g for g in self.gaits if group.applies_to(g.name)]
        if not gaits:
            raise ConfigError(f"{group.where} applies to none of the gaits")
        for path, values in zip(group.fields, group.values, strict=True):
            for i, value in enumerate(values):
                where = f"{group.where}.{path.text}[{i}]"
                point = SweepPoint(((path, value),), group.index)
                _named(where, lambda p=point: self._check_point(p, gaits))
        for point in group.points():
            where = f"{group.where} at {point.label}"
            _named(where, lambda p=point: self._check_point(p, gaits))

    def planner_config(
        self, gait: GaitSpec, planner: PlannerSpec, point: SweepPoint = NO_POINT
    ) -> PlannerConfig:
        """The gait's config with the planner's overrides and the point's config fields."""
        overrides = deep_merge(planner.overrides, point.planner_overrides(planner.mode))
        return apply_overrides(gait.config, overrides, f"planner {planner.name!r}")

    def scenario(
        self,
        gait: GaitSpec,
        name: str,
        point: SweepPoint = NO_POINT,
        engine: str | None = None,
    ) -> ScenarioConfig:
        """The paper scenario ``name`` for the gait and its robot (Solo12's numbers scaled to
        it, :func:`~robust_centroidal.sim.scenario.scenario_for`), with the spec's simulation
        overrides, the point's scenario fields and ``engine`` (default: the first of
        :attr:`engine_names`)."""
        overrides = deep_merge(self.simulation, point.simulation_overrides())
        overrides["engine"] = engine or self.engine_names[0]
        return with_overrides(
            gait.gait_type, name, overrides, "campaign.simulation", gait.config.robot
        )

    def controller_arm(self, arm: ControllerArm, point: SweepPoint = NO_POINT) -> ControllerArm:
        """The controller arm with the point's options."""
        return arm.with_options(point.controller_options(arm.name))

    def points(self, gait: GaitSpec) -> list[SweepPoint]:
        """The sweep points of a gait, in spec order (``[NO_POINT]`` without a sweep)."""
        return points_for(self.sweep, gait.name)

    def cells(self) -> list[CampaignCell]:
        """Every (gait, planner, controller, scenario, point, engine), in spec order (gait,
        point, planner, controller, scenario, engine)."""
        return [
            CampaignCell(g, p, self.controller_arm(c, pt), s, pt, e)
            for g in self.gaits
            for pt in self.points(g)
            for p in self.planners
            for c in self.controllers
            if c.pairs_with(p.name)
            for s in self.scenarios
            for e in self.engine_names
        ]

    def swept_fields(self) -> list[str]:
        """The swept paths of every group, in order, each once."""
        return list(dict.fromkeys(p.text for g in self.sweep for p in g.fields))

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

    def with_settings(
        self, settings: Sequence[tuple[str, Any]], option: str = "--set"
    ) -> CampaignSpec:
        """Copy with ``(FIELD, VALUE)`` settings: a dotted path
        (:mod:`robust_centroidal.config.field_paths`;
        planner config fields go to every planner, a nominal planner skipping ``uncertainty``;
        ``simulation.*`` to every scenario; ``controllers.<arm>.<option>`` to one arm) or one of
        :data:`SETTABLE_KEYS`. Validated like the YAML.

        Raises:
            ConfigError: a bad path or value, or a field the spec sweeps (naming it).
        """
        spec = self
        swept = set(self.swept_fields())
        for text, value in settings:
            if text == "gaits":
                spec = _named(
                    f"{option} gaits",
                    lambda s=spec, v=value: s.with_gaits(_check_list("campaign.gaits", v)),
                )
                continue
            if text in SETTABLE_KEYS:
                spec = _named(
                    f"{option} {text}", lambda s=spec, t=text, v=value: s._replace(**{t: v})
                )
                continue
            arms = [c.name for c in spec.controllers]
            try:
                path = parse_path(text, (PLANNER, SIMULATION, CONTROLLER), arms)
            except ConfigError as exc:
                keys = f" or one of {', '.join(SETTABLE_KEYS)}" if "." not in str(text) else ""
                raise ConfigError(f"{option} {exc}{keys}") from None
            if path.text in swept:
                raise ConfigError(
                    f"{option} {path.text}: the spec sweeps this field; change its values in "
                    "the sweep instead"
                )
            spec = _named(f"{option} {path.text}", lambda s=spec, p=path, v=value: s._set(p, v))
        return spec

    def _replace(self, **changes: Any) -> CampaignSpec:
        return dataclasses.replace(self, **changes)

    def _set(self, path: Any, value: Any) -> CampaignSpec:
        if path.domain == SIMULATION:
            return self._replace(simulation=deep_merge(self.simulation, path.override(value)))
        if path.domain == CONTROLLER:
            arm, option = path.keys
            arms = tuple(
                c.with_options({option: value}) if c.name == arm else c for c in self.controllers
            )
            return self._replace(controllers=arms)
        planners = tuple(
            p
            if p.mode == "nominal" and path.section in ("uncertainty",)
            else dataclasses.replace(p, overrides=deep_merge(p.overrides, path.override(value)))
            for p in self.planners
        )
        return self._replace(planners=planners)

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
            "controllers": [c.to_dict() for c in self.controllers],
            "scenarios": list(self.scenarios),
            "engines": list(self.engine_names),
            "sweep": [g.to_dict() for g in self.sweep],
            "sweep_mode": self.sweep_mode,
            "trials": self.trials,
            "seed": self.seed,
            "simulation": plain(self.simulation),
            "batch_size": self.batch_size,
            "workers": self.workers,
        }


def apply_overrides(
    config: PlannerConfig, overrides: Mapping[str, Any], where: str
) -> PlannerConfig:
    """Validate ``config`` with ``overrides`` deep-merged
    (:func:`~robust_centroidal.config.field_paths.
    apply_planner_overrides`); errors name ``where``."""
    try:
        return apply_planner_overrides(config, overrides)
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


def _parse_arm(
    where: str, item: Any, kind_key: str, kinds: Sequence[str], keys: Sequence[str]
) -> tuple[Mapping[str, Any], str, str]:
    """A planner or controller entry: one of ``kinds`` (short for ``{name: k, kind_key: k}``)
    or a mapping with ``keys``. Returns the mapping, its kind and its name (default: kind)."""
    if isinstance(item, str):
        item = {"name": item, kind_key: item}
    if not isinstance(item, Mapping):
        raise ConfigError(
            f"{where} must be one of {', '.join(kinds)} or a mapping with keys "
            f"{', '.join(keys)}, got {item!r}"
        )
    check_keys(item, keys, where)
    kind = Choice(tuple(kinds))(f"{where}.{kind_key}", item.get(kind_key, item.get("name")))
    name = _check_name(f"{where}.name", item.get("name", kind))
    return item, kind, name


def _parse_planner(i: int, item: Any) -> PlannerSpec:
    where = f"campaign.planners[{i}]"
    item, mode, name = _parse_arm(where, item, "mode", PLANNER_MODES, PLANNER_KEYS)
    overrides = check_mapping(f"{where}.overrides", item.get("overrides") or {})
    return PlannerSpec(name=name, mode=mode, overrides=dict(overrides))


def _parse_planners(value: Any) -> tuple[PlannerSpec, ...]:
    items = _check_list("campaign.planners", value)
    return tuple(_parse_planner(i, p) for i, p in enumerate(items))


def _parse_controller(i: int, item: Any) -> ControllerArm:
    from ..control import CONTROLLER_NAMES

    where = f"campaign.controllers[{i}]"
    item, kind, name = _parse_arm(where, item, "controller", CONTROLLER_NAMES, CONTROLLER_KEYS)
    options = check_mapping(f"{where}.options", item.get("options") or {})
    planners = item.get("planners")
    if planners is not None:
        planners = tuple(_check_list(f"{where}.planners", planners))
    return ControllerArm(
        name=name, controller=kind, options=plain(dict(options)), planners=planners
    )


def _parse_controllers(value: Any) -> tuple[ControllerArm, ...]:
    if value is None:
        return (ControllerArm(DEFAULT_CONTROLLER),)
    items = _check_list("campaign.controllers", value)
    return tuple(_parse_controller(i, c) for i, c in enumerate(items))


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
    gaits = _parse_gaits(data["gaits"], base)
    controllers = _parse_controllers(data.get("controllers"))
    mode = data.get("sweep_mode", "product")
    sweep = parse_sweep(
        data.get("sweep"), mode, [g.name for g in gaits], [c.name for c in controllers]
    )
    return CampaignSpec(
        name=data["name"],
        gaits=gaits,
        planners=_parse_planners(data["planners"]),
        scenarios=data.get("scenarios", SCENARIO_NAMES),
        engines=data.get("engines"),
        trials=data.get("trials", 100),
        seed=data.get("seed", 0),
        simulation=data.get("simulation") or {},
        batch_size=data.get("batch_size"),
        workers=data.get("workers"),
        controllers=controllers,
        sweep=sweep,
        sweep_mode=mode,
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
