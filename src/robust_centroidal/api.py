"""The Python API: plan, simulate, check, campaigns and reports, on in-memory objects.

``import robust_centroidal as rc`` re-exports these functions; the command line
(:mod:`robust_centroidal.cli`) is a thin layer over them. Every function validates its input
before any work starts and raises the package's typed errors (:mod:`robust_centroidal.errors`:
``ConfigError`` naming the field and its allowed range, ``PlanFileError``, ``MissingExtraError``
naming the extra to install), never ``SystemExit``; nothing here prints.

Settings use the dotted field paths of :mod:`robust_centroidal.config.field_paths`, given as
keyword arguments with ``__`` for the dots (``gait__step_length=0.2``) or as a mapping
(``**{"gait.step_length": 0.2}``).

Example::

    import robust_centroidal as rc

    plan = rc.plan("solo12_trot", mode="stochastic")  # whole-body, as simulate needs
    trial = rc.simulate(plan, scenario="flat", seed=1, controller="wbc")
    print(trial.metrics["slippage"], trial.fell)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from .errors import ConfigError

if TYPE_CHECKING:
    from .campaign.runner import CampaignProgress, CampaignSummary
    from .campaign.spec import CampaignSpec
    from .config.planner import PlannerConfig
    from .config.scenario import ScenarioConfig
    from .control.base import ControllerSpec
    from .pipeline import PlanningOutcome
    from .plans.motion import MotionPlan
    from .sim.rollout import TrialResult
    from .stochastic.calibration import Calibration

_T = TypeVar("_T")

#: The sample counts and seeds :func:`check` accepts.
CHECK_SAMPLES = (100, 10_000_000)
CHECK_SEEDS = (0, 2**63 - 1)


def dotted(overrides: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """Keyword settings as (dotted path, value) pairs: ``gait__step_length`` ->
    ``gait.step_length`` (a key that already has dots is kept)."""
    return [(key.replace("__", "."), value) for key, value in overrides.items()]


def read_text_input(path: str | Path, what: str, load: Callable[[str], _T]) -> _T:
    """``load(path)`` of a YAML input (a file or a shipped name): a folder, or a file that
    cannot be read as text, is a one-line ConfigError naming ``what``."""
    from .file_checks import text_errors

    if Path(path).is_dir():
        raise ConfigError(f"{what} {path} is a folder, not a file")
    with text_errors(path, what):
        return load(str(path))


def planner_config(
    config: str | Path | PlannerConfig,
    settings: Iterable[tuple[str, Any]] = (),
    option: str = "setting",
) -> PlannerConfig:
    """A planner config: a shipped name (``solo12_trot``, see
    :func:`~robust_centroidal.config.planner.shipped_configs`), a YAML path or a
    :class:`~robust_centroidal.config.planner.PlannerConfig`, with ``settings`` applied.

    Args:
        settings: (dotted path, value) pairs of planner fields (``("gait.step_length", 0.2)``;
            the sections ``gait``, ``cost``, ``constraints``, ``scp``, ``uncertainty``,
            ``wholebody``).
        option: what error messages call the settings (the CLI: ``--set``).

    Raises:
        ConfigError: an unknown name, a bad file, path or value (naming the field).
    """
    from .config.field_paths import config_with_settings
    from .config.planner import PlannerConfig, load_config

    if not isinstance(config, PlannerConfig):
        config = read_text_input(config, "config file", load_config)
    return config_with_settings(config, settings, option=option)


def plan_outcome(
    config: str | Path | PlannerConfig,
    mode: str = "nominal",
    whole_body: bool = True,
    callback: Callable[..., None] | None = None,
) -> PlanningOutcome:
    """:func:`plan` of a config (see :func:`planner_config`), returning the plan together with
    the solver results behind it (:class:`~robust_centroidal.pipeline.PlanningOutcome`: SCP
    result, OCP, whole-body stages, ``converged``)."""
    from .pipeline import plan_motion

    cfg = planner_config(config)
    return plan_motion(cfg, mode=mode, whole_body=whole_body, callback=callback)


def plan(
    config: str | Path | PlannerConfig = "solo12_trot",
    mode: str = "nominal",
    whole_body: bool = True,
    *,
    callback: Callable[..., None] | None = None,
    **overrides: Any,
) -> MotionPlan:
    """Plan a motion: the paper's pipeline (Fig. 1), whole-body DDP warm start -> nominal or
    stochastic SCP (Problems 1-4) -> whole-body DDP tracking.

    Args:
        config: a shipped config name, a YAML path or a ``PlannerConfig``.
        mode: ``"nominal"`` (deterministic SCP) or ``"stochastic"`` (chance-constrained SCP).
        whole_body: plan the whole-body stages too (joint trajectories and torques), which
            :func:`simulate` needs; ``False`` gives the centroidal plan alone (much faster).
        callback: called with each SCP iteration's record (iteration, cost, defect, ratio).
        **overrides: planner config fields (``gait__step_length=0.2``,
            ``uncertainty__friction_risk=0.05``).

    Returns:
        The plan; ``plan.meta["status"]`` says whether the SCP converged (a solver that does
        not converge returns its last iterate and says so there, it does not raise).

    Raises:
        ConfigError: a bad config, mode or override (naming the field and its range).
    """
    cfg = planner_config(config, dotted(overrides))
    return plan_outcome(cfg, mode, whole_body, callback).plan


def load_plan(path: str | Path, whole_body: bool = False) -> MotionPlan:
    """Read a plan file (``.npz``, :mod:`robust_centroidal.plans.file_format`).

    Args:
        whole_body: require the whole-body trajectory (``q``, ``v``, ``tau``).

    Raises:
        PlanFileError: a missing, damaged or foreign file, or one without what is required.
    """
    from .file_checks import check_npz, npz_errors
    from .plans.file_format import load_plan as read_plan

    path = check_npz(path, "plan file")
    with npz_errors(path, "plan file"):
        return read_plan(path, whole_body=whole_body)


def save_plan(plan: MotionPlan, path: str | Path) -> Path:
    """Write ``plan`` to a plan file (``.npz``; parent folders created); returns the path.

    Raises:
        ConfigError: ``path`` is a folder or lies below a file.
    """
    from .file_checks import check_output
    from .plans.file_format import save_plan as write_plan

    return write_plan(plan, check_output(path, "plan file"))


def _as_plan(plan: MotionPlan | str | Path, whole_body: bool) -> MotionPlan:
    from .plans.motion import MotionPlan

    if isinstance(plan, MotionPlan):
        if whole_body and not plan.has_whole_body:
            from .errors import PlanFileError

            raise PlanFileError(
                "the plan has no whole-body trajectory: plan it with rc.plan(..., "
                "whole_body=True) (the CLI: plan --whole-body)"
            )
        return plan
    return load_plan(plan, whole_body=whole_body)


def scenario_settings(overrides: Mapping[str, Any]) -> list[tuple[str, Any]]:
    """Keyword scenario settings as (path, value) pairs: ``push_sigma`` and
    ``simulation__push_sigma`` -> ``simulation.push_sigma``, ``debris__debris_count`` ->
    ``simulation.debris.debris_count``."""
    out = []
    for key, value in dotted(overrides):
        out.append((key if key.startswith("simulation.") else f"simulation.{key}", value))
    return out


def trial_scenario(
    plan: MotionPlan,
    scenario: str | ScenarioConfig,
    settings: Iterable[tuple[str, Any]] = (),
    option: str = "setting",
) -> ScenarioConfig:
    """The scenario of a trial of ``plan``: a name (the paper's scenario for the plan's gait,
    scaled to its robot) with ``settings`` applied, or a ``ScenarioConfig`` as it is.

    Args:
        settings: (dotted path, value) pairs of scenario fields (``("simulation.push_sigma",
            3.87)``, ``("simulation.debris.debris_count", 60)``).
        option: what error messages call the settings (the CLI: ``--set``).

    Raises:
        ConfigError: an unknown scenario or field, a bad value.
    """
    settings = list(settings)
    from .config.field_paths import simulation_with_settings
    from .config.scenario import ScenarioConfig
    from .sim.scenario import scenario_for, with_overrides

    if isinstance(scenario, ScenarioConfig):
        if settings:
            raise ConfigError("scenario settings apply to a scenario name, not a ScenarioConfig")
        return scenario
    scenario_for(plan.gait_type, scenario)  # an unknown name or gait: a one-line error
    overrides = simulation_with_settings({}, settings, option=option)
    return with_overrides(plan.gait_type, scenario, overrides, option, plan.robot)


def simulate(
    plan: MotionPlan | str | Path,
    scenario: str | ScenarioConfig = "flat",
    seed: int = 0,
    controller: str | ControllerSpec = "pd",
    *,
    controller_options: Mapping[str, Any] | None = None,
    video: str | Path | None = None,
    gui: bool = False,
    **overrides: Any,
) -> TrialResult:
    """Simulate one trial of a whole-body plan at 1 kHz (paper §4.1): the push (and debris)
    drawn from ``seed``, the same seed giving the same trial bit for bit.

    Args:
        plan: a whole-body ``MotionPlan`` or the path of its plan file.
        scenario: ``"flat"`` or ``"debris"`` (the paper's, scaled to the plan's robot), or a
            ``ScenarioConfig``.
        seed: the trial seed (push and debris draws), >= 0.
        controller: ``"pd"`` (joint PD, eq. 19), ``"wbc"`` (whole-body QP executing the plan's
            feedback policy), ``"mpc"`` (receding-horizon centroidal MPC), or a controller spec
            of :func:`robust_centroidal.control.make_controller`.
        controller_options: the named controller's options (``{"mode": "stochastic"}`` for a
            stochastic MPC).
        video: also render an offscreen video to this path (needs the ``video`` extra).
        gui: watch the trial in the PyBullet GUI.
        **overrides: scenario fields (``push_sigma=3.87``, ``friction=0.5``,
            ``debris__debris_count=60`` for one scenario).

    Returns:
        The trial: ``metrics`` (a dict: ``fell``, ``slippage``, ``tracking_cost``, ...),
        ``series`` (time series), the push and debris drawn.

    Raises:
        ConfigError: a bad scenario, controller, option or seed.
        PlanFileError: a plan without a whole-body trajectory, or one that does not fit its robot.
        MissingExtraError: ``video`` without the ``video`` extra.
    """
    from .control import make_controller
    from .sim import run_trial
    from .validation import check_int

    trial_plan = _as_plan(plan, whole_body=True)
    seed = check_int("seed", seed, 0)
    if video is not None:
        from .errors import require_extra
        from .file_checks import check_output

        require_extra("video", "a trial video")
        check_output(video, "video")
    config = trial_scenario(trial_plan, scenario, scenario_settings(overrides))
    if isinstance(controller, str):
        controller = make_controller(controller, controller_options, kp=config.kp, kd=config.kd)
    elif controller_options:
        raise ConfigError("controller_options apply to a controller name, not a controller spec")
    return run_trial(trial_plan, config, seed, video_path=video, gui=gui, controller=controller)


def check(
    plan: MotionPlan | str | Path,
    samples: int = 4000,
    seed: int = 0,
    *,
    mu_sigma: float | None = None,
    progress: Callable[[int], None] | None = None,
) -> Calibration:
    """Calibrate a plan's friction chance constraints by Monte Carlo: sample its own
    uncertainty model (additive noise per Euler step, contact positions) through the nonlinear
    centroidal dynamics (5b) under its feedback policy (TV-LQR gains for a plan without gains)
    and compare each foot's violation rate with its risk (eq. 12).

    Args:
        samples: Monte Carlo samples, in [100, 10^7].
        seed: random seed, >= 0.
        mu_sigma: the standard deviation of the floor's friction coefficient about the plan's
            mu, in [0, 1] (default: the plan's ``uncertainty.mu_sigma``; 0: the plan's mu).
        progress: called with the number of samples done after each chunk.

    Returns:
        The calibration: ``exceeded`` per foot, ``foot_summaries()`` (plain dicts),
        ``to_dict()`` (JSON), the per-knot rates and covariances.

    Raises:
        ConfigError: samples or seed out of range.
        PlanFileError: a damaged plan file.
    """
    from .stochastic.calibration import calibrate, closed_loop_model
    from .validation import check_int, check_range

    samples = check_int("samples", samples, *CHECK_SAMPLES)
    seed = check_int("seed", seed, *CHECK_SEEDS)
    model = closed_loop_model(_as_plan(plan, whole_body=False))
    if mu_sigma is not None:
        model = dataclasses.replace(model, mu_sigma=check_range("mu_sigma", mu_sigma, 0.0, 1.0))
    return calibrate(model, samples, seed, progress=progress)


def campaign_spec(
    spec: str | Path | Mapping[str, Any] | CampaignSpec,
    settings: Iterable[tuple[str, Any]] = (),
    option: str = "setting",
) -> CampaignSpec:
    """A validated campaign spec: a shipped name (``paper``, ``feedback``, ...), a spec YAML
    path, a mapping or a ``CampaignSpec``, with ``settings`` applied.

    Args:
        settings: (dotted path, value) pairs: planner fields (every planner),
            ``simulation.<field>``, ``controllers.<arm>.<option>``, or ``trials``, ``seed``,
            ``name``.
        option: what error messages call the settings (the CLI: ``--set``).

    Raises:
        ConfigError: an unknown name, a bad file, field or value.
    """
    from .campaign import load_campaign_spec

    if isinstance(spec, str | Path):
        spec = read_text_input(spec, "campaign spec", load_campaign_spec)
    return load_campaign_spec(spec).with_settings(list(settings), option=option)


def run_campaign(
    spec: str | Path | Mapping[str, Any] | CampaignSpec,
    out: str | Path,
    trials: int | None = None,
    workers: int | None = None,
    resume: bool = False,
    *,
    executor: str = "local",
    address: str | None = None,
    progress: bool | Callable[[CampaignProgress], Any] = False,
    **overrides: Any,
) -> CampaignSummary:
    """Run (or resume) a Monte Carlo campaign into the SQLite database ``out``: every (gait,
    planner) planned once, every cell's trial i with the same seed (common random numbers).

    Args:
        spec: a shipped spec name (``paper``, ``feedback``, ...), a spec YAML path, a mapping
            or a ``CampaignSpec``.
        out: the database; plans and trial files are written beside it.
        trials: trials per cell instead of the spec's.
        workers: worker processes (default: the CPU count).
        resume: finish a campaign already in ``out`` (only missing trials run).
        executor: ``"local"`` (process pool), ``"serial"`` or ``"ray"`` (the ``ray`` extra).
        address: a Ray cluster's address (``ray`` only).
        progress: a progress bar on stderr (True), nothing (False) or a callback.
        **overrides: spec fields by dotted path (planner fields for every planner,
            ``simulation__push_sigma``, ``controllers__wbc__w_force``, ``seed``, ...).

    Raises:
        ConfigError: a bad spec, setting, executor or worker count (before any work).
        CampaignError: ``out`` holds this campaign's trials and ``resume`` is False.
    """
    from .campaign import run_campaign as run
    from .file_checks import check_output

    checked = campaign_spec(spec, dotted(overrides))
    out = check_output(out, "database")
    return run(
        checked,
        out,
        trials=trials,
        workers=workers,
        executor=executor,
        address=address,
        resume=resume,
        progress=progress,
    )


def report(
    database: str | Path,
    out: str | Path,
    *,
    campaign: str | None = None,
    baseline: str | None = None,
    compare: str | None = None,
    format: str = "both",
    viewer: bool = True,
    viewer_cell: str | None = None,
    viewer_trial: int | None = None,
) -> Path:
    """Write a campaign's report folder: the paper's figures, every arm's outcomes, the paired
    comparison of two arms (``summary.md``, ``summary.csv``, ``report.json``) and the index
    page(s).

    Args:
        campaign: the campaign to report (default: the database's only one).
        baseline: the baseline arm, compared trial by trial (a planner, or planner+controller;
            default: the spec's first planner).
        compare: the arm compared with it (default: the other one, when there are two).
        format: ``"md"`` (``index.md``), ``"html"`` (``index.html``: one self-contained page,
            the ``html`` extra) or ``"both"``.
        viewer: put the 3-D viewer of one trial pair in ``index.html`` (the ``viewer`` extra).
        viewer_cell: that pair's cell (``GAIT/SCENARIO``; default: the first cell).
        viewer_trial: its trial index (default: the pair of the cell's median slippage
            difference).

    Returns:
        The index page: ``index.md``, or ``index.html`` with ``format="html"``.

    Raises:
        ConfigError: an unknown campaign, arm, format, viewer cell or trial.
        MissingExtraError: the HTML page or its viewer without their extra.
    """
    from .file_checks import check_output
    from .reporting import build_report

    out = check_output(out, "report folder", folder=True)
    return build_report(
        database,
        out,
        campaign=campaign,
        baseline=baseline,
        compare=compare,
        format=format,
        viewer=viewer,
        viewer_cell=viewer_cell,
        viewer_trial=viewer_trial,
    )


def derive_config(
    robot: str, source: str | Path = "solo12_trot", out: str | Path | None = None
) -> PlannerConfig:
    """Carry a Solo12 planner config over to another robot by dynamic similarity
    (:mod:`robust_centroidal.robot.scaling`: Froude time, leg-length lengths, weights and
    noise in the robot's units).

    Args:
        robot: an example-robot-data quadruped (``"go2"``, ``"anymal"``, ...).
        source: the Solo12 config (a shipped name or a YAML path).
        out: also write it as YAML (the shipped ``go2_trot`` etc. are this output).

    Raises:
        ConfigError: a bad source config; RobotError: a robot that cannot be loaded.
    """
    from .config.planner import config_from_dict, dump_yaml, read_config_data
    from .file_checks import check_output
    from .robot.model import load_robot
    from .robot.scaling import REFERENCE_ROBOT, robot_scale
    from .robot.scaling import derive_config as derive

    if out is not None:
        check_output(out, "config file")
    data, _ = read_text_input(source, "config file", read_config_data)
    config_from_dict(data or {})  # a bad source is a one-line error here
    model = load_robot(robot)
    derived = derive(data or {}, model)
    config = config_from_dict(derived)
    if out is not None:
        scale = robot_scale(model)
        dump_yaml(derived, out)
        header = (
            f"# {derived['name']}: {source} carried over from {REFERENCE_ROBOT} by dynamic "
            f"similarity (robust_centroidal.robot.scaling):\n# leg length ratio "
            f"{scale.length:.4f}, mass ratio {scale.mass:.4f} ({model.mass:.2f} kg, leg "
            f"{model.leg_length:.3f} m).\n# Written by `robust-centroidal derive-config {robot} "
            f"--from {source}`.\n"
        )
        path = Path(out)
        path.write_text(header + path.read_text())
    return config
