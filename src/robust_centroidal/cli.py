"""Command-line interface: parse -> load config -> call the library -> write -> exit code.

User mistakes (bad config values, missing files) end with a one-line ``error: ...`` message and
exit code 2; a solver that does not converge writes its result and exits with code 1.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from .errors import RobustCentroidalError

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_USAGE = 0, 1, 2


def _add_plan(sub: argparse._SubParsersAction) -> None:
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
        choices=["nominal", "stochastic"],
        default="nominal",
        help="deterministic SCP or chance-constrained stochastic SCP (default: %(default)s)",
    )
    p.add_argument("--whole-body", action="store_true", help="add the whole-body DDP stage")
    p.add_argument("--out", required=True, type=Path, help="plan file to write (.npz)")
    p.add_argument("--plot", type=Path, help="also draw the plan to this image (.png, .svg)")
    p.set_defaults(func=_cmd_plan)


def _cmd_plan(args: argparse.Namespace) -> int:
    from .config import load_config
    from .io import save_plan
    from .pipeline import plan_motion

    config = load_config(args.config)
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

    outcome = plan_motion(config, mode=args.mode, whole_body=args.whole_body, callback=progress)
    path = save_plan(outcome.plan, args.out)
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
        from .plots import plot_plan

        other = None
        if args.mode == "stochastic":
            nominal = plan_motion(config, mode="nominal")
            other = nominal.plan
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
    p.set_defaults(func=_cmd_simulate)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .sim import load_plan_for_sim, run_trial, save_trial, scenario_for

    plan = load_plan_for_sim(args.plan)
    scenario = scenario_for(plan.gait_type, args.scenario)
    result = run_trial(plan, scenario, args.seed, video_path=args.video, gui=args.gui)
    path = save_trial(result, args.out)
    m = result.metrics
    print(
        f"{args.scenario} trial, seed {args.seed}: {'FELL' if m['fell'] else 'completed'}; "
        f"slippage {m['slippage']:.4f} m, tracking cost {m['tracking_cost']:.4g}, "
        f"max |f_t|/f_z {m['max_tangential_ratio']:.3f}"
    )
    print(f"wrote {path}")
    if args.video:
        print(f"wrote {args.video}")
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
    for extra in _EXTRA_COMMANDS:
        extra(sub)
    return parser


_EXTRA_COMMANDS: list = []


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args))
    except RobustCentroidalError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
