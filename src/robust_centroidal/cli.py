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
        summary = stage.summary() if hasattr(stage, "summary") else stage
        print(f"  {name}: {summary}")
    print(f"wrote {path}")
    if args.plot:
        from .plots import plot_plan

        other = None
        if args.mode == "stochastic":
            nominal = plan_motion(config, mode="nominal")
            other = nominal.plan
        print(f"wrote {plot_plan(outcome.plan, args.plot, other=other)}")
    return EXIT_OK if outcome.converged else EXIT_NOT_CONVERGED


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
