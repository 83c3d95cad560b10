"""Command-line interface: parse -> load config -> call the library -> write -> exit code.

User mistakes (bad config values, missing files) end with a one-line ``error: ...`` message and
exit code 2; a solver that does not converge writes its result and exits with code 1.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import api
from .errors import ConfigError, RobustCentroidalError

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_USAGE = 0, 1, 2


def _add_set(p: argparse.ArgumentParser, what: str, example: str) -> None:
    """The repeatable ``--set FIELD=VALUE`` option (dotted paths of
    robust_centroidal.config.field_paths) that changes ``what``, with an ``example`` of it."""
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help=f"change {what} (repeatable; the value is read as YAML), e.g. --set {example}",
    )


def _settings(args: argparse.Namespace) -> list[tuple[str, Any]]:
    """The parsed ``--set`` options: (dotted field, YAML value) pairs."""
    from .config.field_paths import parse_setting

    return [parse_setting(text) for text in args.set]


def _add_plan(sub: argparse._SubParsersAction) -> None:
    from .config.planner import PLANNER_MODES

    p = sub.add_parser(
        "plan",
        help="plan a centroidal (and optionally whole-body) motion",
        description=(
            "Plan centroidal momentum and contact-force trajectories with sequential convex "
            "programming (nominal or stochastic), optionally with the whole-body DDP stage, and "
            "write them to a .npz plan file."
        ),
    )
    p.add_argument(
        "--config",
        default="solo12_trot",
        help="shipped config name (solo12_trot, solo12_bound, solo12_pace) or a YAML path "
        "(default: %(default)s)",
    )
    p.add_argument(
        "--mode",
        choices=PLANNER_MODES,
        default="nominal",
        help="deterministic SCP or chance-constrained stochastic SCP (default: %(default)s)",
    )
    p.add_argument("--whole-body", action="store_true", help="add the whole-body DDP stage")
    p.add_argument("--out", required=True, type=Path, help="plan file to write (.npz)")
    p.add_argument("--plot", type=Path, help="also draw the plan to this image (.png, .svg)")
    _add_set(
        p,
        "a planner config field (gait., cost., constraints., scp., uncertainty., "
        "wholebody.; uncertainty.sigma_w_scale scales the noise std devs)",
        "gait.step_length=0.2",
    )
    p.set_defaults(func=_cmd_plan)


def _cmd_plan(args: argparse.Namespace) -> int:
    from .file_checks import check_output

    config = api.planner_config(args.config, _settings(args), option="--set")
    check_output(args.out, "--out")
    if args.plot:
        check_output(args.plot, "--plot")
    log = logging.getLogger("robust_centroidal")

    def progress(record: object) -> None:
        log.info(
            "SCP iteration %d: cost %.6g, defect %.2e, ratio %.3f, %s",
            record.iteration,
            record.cost,
            record.defect,
            record.ratio,
            "accepted" if record.accepted else "rejected",
        )

    outcome = api.plan_outcome(config, args.mode, args.whole_body, callback=progress)
    path = api.save_plan(outcome.plan, args.out)
    meta = outcome.plan.meta
    print(
        f"{config.name} {args.mode}: SCP {meta['status']} in {meta['iterations']} iterations, "
        f"{meta['solve_time_s']:.3f} s, max dynamics defect {meta['max_defect']:.1e}"
    )
    for name, stage in outcome.stages.items():
        print(
            f"  whole-body {name.replace('_', ' ')}: {stage.status.value} in "
            f"{stage.iterations} iterations, {stage.solve_time_s:.2f} s"
        )
    consensus = meta.get("wholebody", {}).get("consensus")
    if consensus:
        print(
            "  consensus (whole-body vs SCP, RMS): CoM {com_rms:.4f} m, linear momentum "
            "{linear_momentum_rms:.4f} kg m/s, angular momentum {angular_momentum_rms:.4f} "
            "kg m^2/s".format(**consensus)
        )
    print(f"wrote {path}")
    if args.plot:
        from .plans.plot import plot_plan

        other = None
        if args.mode == "stochastic":
            other = api.plan(config, "nominal", args.whole_body)
        print(f"wrote {plot_plan(outcome.plan, args.plot, other=other)}")
    return EXIT_OK if outcome.converged else EXIT_NOT_CONVERGED


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="track a whole-body plan in PyBullet under a push (and debris)",
        description=(
            "Simulate a whole-body plan file at 1 kHz in PyBullet with PD tracking (eq. 19), a "
            "random lateral push (and random debris), and write the trial's time series and "
            "metrics (slippage, tracking cost, falls) to a .npz file."
        ),
    )
    p.add_argument("plan", type=Path, help="plan file written by `plan ... --whole-body`")
    p.add_argument(
        "--scenario",
        default="flat",
        help="flat (low friction, push) or debris (low friction, push, random boxes); "
        "default: %(default)s",
    )
    p.add_argument("--seed", type=int, default=0, help="trial seed: push and debris draws")
    p.add_argument("--out", required=True, type=Path, help="trial file to write (.npz)")
    p.add_argument("--video", type=Path, help="also render an offscreen video (.mp4)")
    p.add_argument("--gui", action="store_true", help="watch the trial in the PyBullet GUI")
    p.add_argument(
        "--controller",
        default="pd",
        help="pd (joint PD, eq. 19), wbc (whole-body QP executing the plan's feedback policy) "
        "or mpc (receding-horizon centroidal MPC tracked by the whole-body QP); "
        "default: %(default)s",
    )
    p.add_argument(
        "--mpc-mode",
        help="nominal or stochastic MPC (with --controller mpc; default: nominal)",
    )
    _add_set(
        p,
        "a scenario field (simulation.<field> or simulation.<scenario>.<field>)",
        "simulation.push_sigma=3.87",
    )
    p.set_defaults(func=_cmd_simulate)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .file_checks import check_output

    if args.mpc_mode is not None and args.controller != "mpc":
        raise ConfigError(f"--mpc-mode applies to --controller mpc, not {args.controller!r}")
    check_output(args.out, "--out")
    if args.video:
        check_output(args.video, "--video")
    plan = api.load_plan(args.plan, whole_body=True)
    scenario = api.trial_scenario(plan, args.scenario, _settings(args), option="--set")
    options = {"mode": args.mpc_mode} if args.mpc_mode is not None else None
    result = api.simulate(
        plan,
        scenario,
        args.seed,
        args.controller,
        controller_options=options,
        video=args.video,
        gui=args.gui,
    )
    from .sim import save_trial

    path = save_trial(result, args.out)
    m = result.metrics
    print(result.summary())
    if "mpc" in m:
        st = m["mpc"]
        print(
            f"{st['mode']} MPC: {st['solves']} solves, median {st['median_ms']:.1f} ms, "
            f"p95 {st['p95_ms']:.1f} ms, max {st['max_ms']:.1f} ms, {st['missed_period']} "
            f"slower than the period, {st['not_converged']} not converged"
        )
    print(f"wrote {path}")
    if args.video:
        print(f"wrote {args.video}")
    return EXIT_OK


def _add_executor(p: argparse.ArgumentParser) -> None:
    """``--workers``, ``--executor`` and ``--address``: where a campaign's trials run."""
    p.add_argument("--workers", type=int, help="worker processes (default: CPU count)")
    p.add_argument(
        "--executor",
        choices=["local", "ray", "serial"],
        default="local",
        help="local: a process pool (a crashed trial loses its worker, not the campaign); "
        "serial: in this process; ray: a Ray cluster (default: local)",
    )
    p.add_argument("--address", help="Ray cluster address (with --executor ray)")


def _add_campaign(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "campaign",
        help="run (or resume) a Monte Carlo campaign into an SQLite database",
        description=(
            "Plan every (gait, planner) of a campaign spec once, simulate its trials in every "
            "scenario with common random numbers, and store one row per trial in an SQLite "
            "database (time series in .npz files beside it). Interrupted campaigns resume with "
            "--resume without redoing or duplicating finished trials. With --status, print what "
            "a database holds and what is missing."
        ),
    )
    p.add_argument("spec", nargs="?", help="campaign spec YAML, or a shipped name (paper)")
    p.add_argument("--out", type=Path, help="database to write (results.sqlite)")
    p.add_argument("--trials", type=int, help="trials per cell (default: the spec's)")
    _add_executor(p)
    p.add_argument("--resume", action="store_true", help="finish a campaign already in --out")
    p.add_argument("--status", type=Path, metavar="DB", help="print the state of a database")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_set(
        p,
        "a field of the spec: a planner config field (every planner), simulation.<field>, "
        "controllers.<arm>.<option>, or trials, seed, name, engines, scenarios, gaits (a list "
        "of planner config names or paths)",
        "simulation.push_sigma=3.87 or --set gait.step_length=0.2 or --set 'scenarios=[flat]'",
    )
    p.set_defaults(func=_cmd_campaign)


def _cmd_campaign(args: argparse.Namespace) -> int:
    from .campaign import campaign_status, format_status
    from .file_checks import check_output

    if args.status is not None:
        print(format_status(campaign_status(args.status)))
        return EXIT_OK
    if args.spec is None or args.out is None:
        raise ConfigError("campaign needs a SPEC and --out DB (or --status DB)")
    spec = api.campaign_spec(args.spec, _settings(args), option="--set")
    check_output(args.out, "--out")
    summary = api.run_campaign(
        spec,
        args.out,
        trials=args.trials,
        workers=args.workers,
        executor=args.executor,
        address=args.address,
        resume=args.resume,
        progress=not args.no_progress,
    )
    print(summary.summary())
    print(format_status(campaign_status(args.out)))
    return EXIT_OK


def _add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="figures and tables of a campaign database",
        description=(
            "For one campaign of a database, write the paper's figures (force ratios of the "
            "plans, normalized cumulative slippage and tracking cost of the trials), every "
            "arm's (planner, controller) outcomes and mean metrics, a summary table comparing "
            "two arms trial by trial with paired statistics (summary.md, summary.csv) and the "
            "index page(s) that tie them together: index.md, and index.html, one self-contained "
            "page (figures inlined as SVG, a 3-D viewer of one trial pair: both arms' trial "
            "with the same seed) that works offline and can be sent as one file."
        ),
    )
    p.add_argument("db", type=Path, help="campaign database (results.sqlite)")
    p.add_argument("--out", type=Path, required=True, help="report folder")
    p.add_argument("--campaign", help="campaign to report (default: the database's only one)")
    p.add_argument(
        "--baseline",
        metavar="ARM",
        help="baseline arm: a planner, or planner+controller (default: the spec's first)",
    )
    p.add_argument(
        "--compare",
        metavar="ARM",
        help="arm compared with the baseline (default: the other one, when there are two)",
    )
    p.add_argument(
        "--format",
        choices=("md", "html", "both"),
        default="both",
        help="index page(s) to write: index.md, index.html or both (default: %(default)s); "
        "tables and figures are always written",
    )
    p.add_argument(
        "--viewer-cell",
        metavar="GAIT/SCENARIO",
        help="cell of the trial pair shown in 3-D in index.html (default: the first cell)",
    )
    p.add_argument(
        "--viewer-trial",
        metavar="INDEX",
        type=int,
        help="trial index of that pair (default: the pair with the cell's median slippage "
        "difference)",
    )
    p.add_argument(
        "--no-viewer",
        action="store_true",
        help="index.html without the 3-D viewer (for the paper's study 1 MB instead of 10 MB)",
    )
    p.set_defaults(func=_cmd_report)


def _cmd_report(args: argparse.Namespace) -> int:
    from .file_checks import check_output

    check_output(args.out, "--out", folder=True)
    api.report(
        args.db,
        args.out,
        campaign=args.campaign,
        baseline=args.baseline,
        compare=args.compare,
        format=args.format,
        viewer=not args.no_viewer,
        viewer_cell=args.viewer_cell,
        viewer_trial=args.viewer_trial,
    )
    _print_report(args.out, args.format, "wrote")
    return EXIT_OK


def _print_report(out: Path, format: str, label: str) -> None:
    """Print the summary table of a report written into ``out`` and, after ``label``, each
    index page that a report of ``format`` writes."""
    print((out / "summary.md").read_text(), end="")
    for ext in ("md", "html"):
        if format in (ext, "both"):
            print(f"{label} {out / f'index.{ext}'}")


def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="plan, simulate and report the paper's study in one command",
        description=(
            "Reproduce the study of Gazar et al. 2022 (§4): trot and bound, nominal and "
            "stochastic SCP, flat ground with pushes and debris with pushes. Writes "
            "OUT/results.sqlite and the report in OUT/report/: index.md, and index.html (one "
            "self-contained page) when the html extra is installed, with its 3-D viewer when "
            "the viewer extra is too. Running it again on the same folder finishes what is "
            "missing."
        ),
    )
    p.add_argument("--out", type=Path, required=True, help="study folder")
    p.add_argument("--trials", type=int, default=100, help="trials per cell (default: 100)")
    _add_executor(p)
    p.add_argument("--seed", type=int, help="base seed (default: the paper spec's)")
    p.add_argument(
        "--gaits",
        nargs="+",
        metavar="CONFIG",
        help="planner configs to study instead of solo12_trot solo12_bound, e.g. anymal_trot "
        "go1_trot (the scenarios scale with each config's robot)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_set(
        p,
        "a field of the paper's spec, as for campaign (engines=[pybullet,mujoco] runs the study "
        "in both engines)",
        "simulation.engine=mujoco",
    )
    p.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import dataclasses

    from .campaign import campaign_status, format_status, load_campaign_spec
    from .config.planner import check_int
    from .file_checks import check_output

    spec = load_campaign_spec("paper").with_gaits(args.gaits)
    if args.seed is not None:
        spec = dataclasses.replace(spec, seed=check_int("--seed", args.seed, 0))
    spec = spec.with_trials(args.trials).with_settings(_settings(args))
    check_output(args.out, "--out", folder=True)
    args.out.mkdir(parents=True, exist_ok=True)
    db = args.out / "results.sqlite"
    summary = api.run_campaign(
        spec,
        db,
        workers=args.workers,
        executor=args.executor,
        address=args.address,
        resume=db.exists(),
        progress=not args.no_progress,
    )
    print(
        f"campaign: {summary.ran} trials run, {summary.skipped} already done, "
        f"{summary.wall_s:.1f} s{summary.retry_note()}"
    )
    print(format_status(campaign_status(db)))
    format, viewer = _reproduce_pages()
    api.report(db, args.out / "report", campaign=spec.name, format=format, viewer=viewer)
    _print_report(args.out / "report", format, "report:")
    return EXIT_OK


def _reproduce_pages() -> tuple[str, bool]:
    """The report format and viewer of ``reproduce``: index.html only with the ``html`` extra,
    its 3-D viewer only with the ``viewer`` extra; a note on stderr for each one left out."""
    from .errors import has_extra

    if not has_extra("html"):
        print(
            "note: index.html not written: it needs the html extra "
            "(pip install 'robust-centroidal[html,viewer]'); index.md is",
            file=sys.stderr,
        )
        return "md", False
    if not has_extra("viewer"):
        print(
            "note: index.html without its 3-D viewer: that needs the viewer extra "
            "(pip install 'robust-centroidal[viewer]')",
            file=sys.stderr,
        )
        return "both", False
    return "both", True


def _add_derive_config(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "derive-config",
        help="carry a planner config over to another robot by dynamic similarity",
        description=(
            "Write the planner config of ROBOT derived from a config of Solo12 (shipped name or "
            "YAML path): gait timing in Froude time, lengths with the leg length, weights, "
            "noise, trust region and tolerances in the robot's units (robust_centroidal."
            "scaling). The shipped anymal_*, go1_*, go2_*, a1_* and solo8_* configs are its "
            "output."
        ),
    )
    p.add_argument("robot", help="example-robot-data name, e.g. anymal")
    p.add_argument(
        "--from",
        dest="source",
        default="solo12_trot",
        help="Solo12 config to carry over (default: %(default)s)",
    )
    p.add_argument("--out", type=Path, required=True, help="config file to write (.yaml)")
    p.set_defaults(func=_cmd_derive_config)


def _cmd_derive_config(args: argparse.Namespace) -> int:
    from .file_checks import check_output

    check_output(args.out, "--out")
    api.derive_config(args.robot, args.source, out=args.out)
    print(f"wrote {args.out}")
    return EXIT_OK


#: exit code of ``check`` when a chance constraint is violated beyond Monte Carlo error
EXIT_RISK_EXCEEDED = 1


def _add_check(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check",
        help="calibrate a plan's friction chance constraints by Monte Carlo",
        description=(
            "Sample the plan's own noise model (additive noise per Euler step, contact-position "
            "noise) through the nonlinear centroidal dynamics under its feedback policy (TV-LQR "
            "gains for plans without gains), and print per foot the sampled rate at which its "
            "friction pyramid is violated (worst knot, mean over stance knots) against the "
            "risk, and the linearized covariance against the sample covariance. Exit code 1 "
            "when a rate exceeds the risk beyond Monte Carlo error."
        ),
    )
    p.add_argument("plan", type=Path, help="plan file written by `plan`")
    p.add_argument("--samples", default="4000", help="Monte Carlo samples (default: %(default)s)")
    p.add_argument("--seed", default="0", help="random seed (default: %(default)s)")
    p.add_argument(
        "--mu-sigma",
        default=None,
        help="std of the sampled floor's mu about the plan's, one floor per sample (default: "
        "the plan's uncertainty.mu_sigma; 0: the plan's mu)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--plot", type=Path, help="also draw the rates and covariance errors (.png)")
    p.set_defaults(func=_cmd_check)


def _int_option(name: str, text: str, lo: int, hi: int) -> int:
    from .config.planner import check_int

    try:
        value = int(text)
    except ValueError:
        raise ConfigError(f"{name} must be an integer in [{lo}, {hi}], got {text!r}") from None
    return check_int(name, value, lo, hi)


def _cmd_check(args: argparse.Namespace) -> int:
    import json

    from tqdm import tqdm

    from .file_checks import check_output
    from .stochastic.calibration import format_calibration, plot_calibration

    samples = _int_option("--samples", args.samples, *api.CHECK_SAMPLES)
    seed = _int_option("--seed", args.seed, *api.CHECK_SEEDS)
    mu_sigma = None
    if args.mu_sigma is not None:
        from .validation import check_range

        mu_sigma = check_range("--mu-sigma", args.mu_sigma, 0.0, 1.0)
    if args.plot:
        check_output(args.plot, "--plot")
    plan = api.load_plan(args.plan)
    with tqdm(total=samples, unit="sample", file=sys.stderr, disable=None, leave=False) as bar:
        cal = api.check(
            plan, samples, seed, mu_sigma=mu_sigma, progress=lambda done: bar.update(done - bar.n)
        )
    plot = plot_calibration(cal, args.plot) if args.plot else None
    if args.json:
        out = {"plan": str(args.plan), "mode": plan.meta.get("mode"), **cal.to_dict()}
        out["plot"] = str(plot) if plot else None
        print(json.dumps(out, allow_nan=False))
    else:
        print(f"{args.plan} ({plan.meta.get('mode', '?')} plan)")
        print(format_calibration(cal))
        if plot:
            print(f"wrote {plot}")
    return EXIT_RISK_EXCEEDED if cal.exceeded.any() else EXIT_OK


def _add_view(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="3-D view of a plan or trial file (meshcat): one offline HTML page, or live",
        description=(
            "Show a plan file (whole-body motion, contact forces, friction and backed-off "
            "pyramids, CoM path and covariance ellipsoids) or a trial file (measured motion, "
            "forces, push, debris, slipping feet; with --plan, overlaid on the planned motion) "
            "in 3-D with meshcat, animated at real time. Without --html or --open it writes "
            "FILE with the suffix .html."
        ),
    )
    p.add_argument("file", type=Path, help="plan file (plan --out) or trial file (simulate --out)")
    p.add_argument("--html", type=Path, help="write one self-contained HTML page (works offline)")
    p.add_argument(
        "--open", action="store_true", help="serve the scene live in meshcat until Ctrl-C"
    )
    p.add_argument("--plan", type=Path, help="for a trial: the plan file it tracked (overlaid)")
    p.add_argument(
        "--robot",
        help="for a trial: example-robot-data name (default: the robot the trial file names; "
        "solo12 for files that name none)",
    )
    p.add_argument(
        "--max-faces",
        type=int,
        default=None,
        metavar="N",
        help="face budget of each robot mesh on the page, >= 100 (default 8000): larger meshes "
        "are decimated (Go1's trunk has 351k faces)",
    )
    p.set_defaults(func=_cmd_view)


def _cmd_view(args: argparse.Namespace) -> int:
    from .errors import require_extra

    require_extra("viewer", "robust-centroidal view")
    from .file_checks import check_output
    from .viewer import TrialData, build_plan_scene, build_trial_scene, load_viewable
    from .viewer.meshes import DEFAULT_MAX_FACES, check_max_faces

    max_faces = DEFAULT_MAX_FACES if args.max_faces is None else args.max_faces
    max_faces = check_max_faces(max_faces, "--max-faces")
    if args.html:
        check_output(args.html, "--html")
    source = load_viewable(args.file)
    if isinstance(source, TrialData):
        plan = None
        if args.plan:
            plan = api.load_plan(args.plan)
        if args.robot is None and source.robot is None and plan is None:
            print(
                f"note: {args.file} does not name its robot; drawing solo12 (pass --robot NAME)",
                file=sys.stderr,
            )
        scene = build_trial_scene(source, plan=plan, robot=args.robot)
    else:
        if args.plan or args.robot:
            raise ConfigError(f"--plan and --robot apply to trial files; {args.file} is a plan")
        scene = build_plan_scene(source)
    html = args.html
    if html is None and not args.open:
        html = args.file.with_suffix(".html")
    if html is not None:
        from .viewer import export_html

        path = export_html(scene, html, max_faces)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, {scene.n_frames} frames)")
    if args.open:
        import time
        import webbrowser

        from .viewer import serve

        vis = serve(scene, max_faces)
        print(f"serving {scene.title} at {vis.url()} (Ctrl-C to stop)")
        webbrowser.open(vis.url(), new=2)
        try:
            while True:
                time.sleep(3600)
        finally:
            vis.window.server_proc.kill()
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="robust-centroidal",
        description=(
            "Robust centroidal motion generation for legged robots: nominal and stochastic "
            "(chance-constrained) SCP, whole-body DDP, PyBullet Monte Carlo trials and reports."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log solver progress")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_plan(sub)
    _add_simulate(sub)
    _add_campaign(sub)
    _add_report(sub)
    _add_reproduce(sub)
    _add_check(sub)
    _add_derive_config(sub)
    _add_view(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # The planners' dense algebra is on 9x9 to 45x45 matrices, where BLAS threads only add
    # hand-off latency (docs/decisions/blas_threads.md); set before numpy loads, an explicit
    # setting wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    from .file_checks import one_line

    try:
        return int(args.func(args))
    except RobustCentroidalError as exc:
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # a file that cannot be read or written
        where = f"{exc.filename}: " if exc.filename else ""
        print(
            f"error: {where}{one_line(exc) if not exc.strerror else exc.strerror}", file=sys.stderr
        )
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
