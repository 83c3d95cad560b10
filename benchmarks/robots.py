"""The robot gallery of the README: every shipped robot config planned, tracked and pictured.

For each robot x gait (the shipped ``<robot>_<gait>`` configs, derived from Solo12's by
``robust_centroidal.robot.scaling``): the solve time of the nominal and of the stochastic centroidal
SCP, the time of the stochastic whole-body pipeline (DDP warm start, SCP, DDP tracking), and
trials of that whole-body plan in the robot's ``flat`` scenario (Solo12's numbers scaled to it):
without the push on the paper's floor (mu = 0.4) and on the plan's friction (0.5), and with the
push of seed 0. Slip is per foot, as a share of the distance the base walked; the tracking cost
is in Solo12 units (the scenario's tracking weights are scaled to the robot). The MuJoCo
column: whether the robot stands 2 s at ``q0`` under ``pd`` (its flat scenario's gains) and the
push-free trial on mu = 0.4, in MuJoCo. Prints a Markdown table and writes one picture per robot
(a PyBullet render of the plan's middle knot) to ``docs/figures/robot_<name>.png``.

With ``--push-tolerance`` it prints instead how large a lateral push each robot withstands when
it stands still under the ``pd`` law (19) with its flat scenario's gains (and with twice them):
the push of the scenario's Froude-scaled duration along +y at ``push_start_min``, then 1 s of
standing; bisection on the force as a share of the weight. This is the robot's own margin for the
scenario's push (61 % of the weight for every robot).

    python benchmarks/robots.py [--robots solo12 anymal ...] [--gaits trot bound] [--no-pictures]
    python benchmarks/robots.py --push-tolerance [--robots ...]
    python benchmarks/robots.py --fall-rates [--robots ...] [--seeds 40] [--workers 2]

With ``--fall-rates`` it prints how often the stochastic whole-body trot of each robot falls in
its ``flat`` scenario (with the push) over seeds ``0 .. seeds-1``, per controller: ``pd`` with the
scenario's gains, the same law with the gains times 2 and 3 (a diagnostic: do stiffer joints
help?), ``wbc`` (the plan's feedback policy), ``mpc`` (nominal centroidal MPC), and the robust
closed loop of the robust_loop spec, ``wbc_robust`` (the plan's backed-off pyramid) and
``smpc_robust`` (stochastic MPC, ``sigma0: plan``, backed-off tracking QP), ``smpc_robust_cone``
(its QP on the inscribed pyramid) and ``wbc_relaxed`` / ``smpc_robust_cone_relaxed`` (a QP the
torque limits make infeasible solved without them), with Wilson 95 %
intervals, and whether seed 0 completes. ``--mu-sigma`` plans with that
``uncertainty.mu_sigma`` (robust_loop's stochastic planner: 0.05).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from robust_centroidal.config.planner import load_config
from robust_centroidal.pipeline import plan_motion
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import run_trial, scenario_for
from robust_centroidal.sim.disturbance import trial_streams
from robust_centroidal.sim.synthetic import standing_plan

ROBOTS = ("solo12", "anymal", "go1", "go2", "a1", "solo8")
GAITS = ("trot", "bound")
FIGURES = Path(__file__).resolve().parents[1] / "docs" / "figures"


@contextlib.contextmanager
def _bullet_to_stderr() -> Iterator[None]:
    """Bullet writes its URDF warnings to the C-level stdout: send them to stderr meanwhile, so
    that stdout is the table."""
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(2, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _timed(config, mode: str, whole_body: bool) -> tuple[object, float]:
    start = time.perf_counter()
    outcome = plan_motion(config, mode=mode, whole_body=whole_body)
    return outcome, time.perf_counter() - start


def _trial(plan, robot: str, **changes) -> dict:
    scenario = scenario_for(plan.gait_type, "flat", robot).with_(**changes)
    res = run_trial(plan, scenario, seed=0)
    m = res.metrics
    x = res.series["base_position"][:, 0]
    walked = max(float(x[-1] - x[0]), 1e-9)
    return {
        "ok": not m["fell"] and not m["non_foot_contact"],
        "fell": m["fell"],
        "slip": 100.0 * m["slippage"] / len(plan.feet) / walked,
        "tracking": m["tracking_cost"],
        "push": float(np.linalg.norm(res.push.force)),
    }


def push_tolerance(
    name: str, gain: float = 1.0, bisections: int = 7, hold: float = 1.0
) -> tuple[float, float]:
    """Bracket (withstood, fell) of the +y push, in shares of the weight, on ``name`` standing at
    ``q0`` under ``pd`` with its flat scenario's gains times ``gain`` (see the module docstring).

    The push is the scenario's own draw (seed 0, y axis only) with its sigma set so that the
    drawn force is the share wanted; the plan ends with the push, so that it starts at
    ``push_start_min``, and ``hold`` s of standing follow.
    """
    robot = load_robot(name)
    base = scenario_for("stand", "flat", name)
    push_rng, _ = trial_streams(0)
    push_rng.random()
    z_y = float(push_rng.standard_normal(2)[1])  # the seed's unit y draw (draw_push's order)
    assert z_y > 0.1, z_y
    dt = 0.01
    plan = standing_plan(robot, n_intervals=round((base.push_start_min + base.push_duration) / dt))
    weight = robot.mass * float(np.linalg.norm(robot.gravity))

    def falls(share: float) -> bool:
        scenario = base.with_(
            push_axes=("y",),
            push_sigma=share * weight / z_y,
            kp=base.kp * gain,
            kd=base.kd * gain,
            extra_time=hold,
        )
        return bool(run_trial(plan, scenario, seed=0).metrics["fell"])

    lo, hi = 0.0, 2.0
    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if falls(mid) else (mid, hi)
    return lo, hi


_BACKED_OFF = {"cone": "backed_off"}
#: The backed-off pyramid inscribed in the cone (docs/studies/robust_loop_cone.yaml).
_INSCRIBED = {"cone": "backed_off", "friction_scale": 0.5**0.5}
#: Arms of ``--fall-rates``: (label, controller, options, gain factor of the scenario's kp, kd).
FALL_ARMS = (
    ("pd", "pd", None, 1.0),
    ("pd, gains x 2", "pd", None, 2.0),
    ("pd, gains x 3", "pd", None, 3.0),
    ("wbc", "wbc", None, 1.0),
    ("mpc", "mpc", None, 1.0),
    ("wbc_robust", "wbc", _BACKED_OFF, 1.0),
    ("smpc_robust", "mpc", {"mode": "stochastic", "sigma0": "plan", "wbc": _BACKED_OFF}, 1.0),
    ("smpc_robust_cone", "mpc", {"mode": "stochastic", "sigma0": "plan", "wbc": _INSCRIBED}, 1.0),
    # a QP the torque limits make infeasible solved without them (docs/decisions/
    # relaxed_torque_limits.md)
    ("wbc_relaxed", "wbc", {"relax_torque_limits": True}, 1.0),
    (
        "smpc_robust_cone_relaxed",
        "mpc",
        {
            "mode": "stochastic",
            "sigma0": "plan",
            "wbc": {**_INSCRIBED, "relax_torque_limits": True},
        },
        1.0,
    ),
)


def _fall_trial(job: tuple) -> tuple[str, str, int, bool]:
    """One flat trial (push on) of the plan file ``path``: (robot, arm label, seed, fell)."""
    from robust_centroidal.control import make_controller
    from robust_centroidal.plans.file_format import load_plan

    path, label, controller, options, gain, seed = job
    plan = load_plan(path, whole_body=True)
    scenario = scenario_for(plan.gait_type, "flat", plan.robot)
    scenario = scenario.with_(kp=gain * scenario.kp, kd=gain * scenario.kd)
    spec = make_controller(controller, options, kp=scenario.kp, kd=scenario.kd)
    with _bullet_to_stderr():
        fell = bool(run_trial(plan, scenario, seed, controller=spec).metrics["fell"])
    return plan.robot, label, seed, fell


def _print_fall_rates(
    names: list[str], seeds: int, workers: int, arms: list[str] | None = None, mu_sigma: float = 0.0
) -> None:
    import multiprocessing
    import tempfile
    from concurrent.futures import ProcessPoolExecutor

    from tqdm import tqdm

    from arms import wilson
    from robust_centroidal.config.field_paths import apply_planner_overrides
    from robust_centroidal.plans.file_format import save_plan

    chosen = [arm for arm in FALL_ARMS if arms is None or arm[0] in arms]
    overrides = {"uncertainty": {"mu_sigma": mu_sigma}} if mu_sigma else {}
    with tempfile.TemporaryDirectory() as tmp:
        jobs = []
        for name in names:
            config = apply_planner_overrides(load_config(f"{name}_trot"), overrides)
            outcome = plan_motion(config, mode="stochastic", whole_body=True)
            if not outcome.plan.has_whole_body:
                print(f"{name}: no whole-body plan ({outcome.scp.status.value})", file=sys.stderr)
                continue
            path = str(save_plan(outcome.plan, Path(tmp) / f"{name}.npz"))
            jobs += [(path, a, c, o, g, s) for a, c, o, g in chosen for s in range(seeds)]
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            results = list(tqdm(pool.map(_fall_trial, jobs), total=len(jobs), file=sys.stderr))
    fell = {(r, a, s): f for r, a, s, f in results}
    print(
        f"Falls of the stochastic whole-body trot (mu_sigma {mu_sigma:g}), flat with the push, "
        f"seeds 0-{seeds - 1}:"
    )
    print("| robot | " + " | ".join(a for a, _, _, _ in chosen) + " |")
    print("|---|" + "---|" * len(chosen))
    for name in dict.fromkeys(r for r, _, _, _ in results):
        cells = []
        for arm, _, _, _ in chosen:
            k = sum(fell[(name, arm, s)] for s in range(seeds))
            lo, hi = wilson(k, seeds)
            seed0 = "fell" if fell[(name, arm, 0)] else "done"
            cells.append(f"{k} / {seeds} [{lo:.0f}, {hi:.0f}] %, seed 0 {seed0}")
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


def _print_push_tolerance(names: list[str], bisections: int) -> None:
    print(
        "| robot | stance half-width / CoM height | standing push withstood, % of weight "
        "(scaled gains) | (gains x 2) |"
    )
    print("|---|---:|---|---|")
    for name in names:
        robot = load_robot(name)
        half_width = float(np.abs(robot.feet0[:, 1] - robot.com0[1]).mean())
        cells = []
        for gain in (1.0, 2.0):
            with _bullet_to_stderr():
                lo, hi = push_tolerance(name, gain, bisections)
            cells.append(f"{100 * lo:.0f}-{100 * hi:.0f}")
        print(
            f"| {name} | {half_width / robot.com0[2]:.2f} | {cells[0]} | {cells[1]} |", flush=True
        )


def picture(plan, robot_name: str, path: Path, size: tuple[int, int] = (480, 360)) -> Path:
    """A TinyRenderer image of the plan's middle configuration on a floor [png]."""
    import imageio.v3 as iio

    from robust_centroidal.sim.engine import actuated_joint_names
    from robust_centroidal.sim.world import (
        FLOOR_COLOR,
        FLOOR_VISUAL_HALF_EXTENT,
        connect,
        ground_offset,
        load_robot_body,
        reset_robot,
    )

    robot = load_robot(robot_name)
    client = connect(robot.gravity)
    try:
        handles = load_robot_body(
            client,
            robot.urdf_path,
            actuated_joint_names(robot.model),
            list(robot.feet),
            visual=True,
            links_without_inertia=robot.links_without_inertia,
            base_links=robot.base_links,
        )
        reset_robot(client, handles, robot.q0, np.zeros(robot.model.nv))
        ground = ground_offset(client, handles)
        k = plan.q.shape[0] // 2
        reset_robot(client, handles, plan.q[k], np.zeros(robot.model.nv))
        half = FLOOR_VISUAL_HALF_EXTENT
        shape = client.createVisualShape(
            client.GEOM_BOX, halfExtents=[half, half, 1e-3], rgbaColor=FLOOR_COLOR
        )
        client.createMultiBody(0.0, -1, shape, basePosition=[plan.q[k][0], 0.0, ground - 1e-3])
        target = [float(plan.q[k][0]), float(plan.q[k][1]), float(plan.q[k][2]) * 0.6]
        view = client.computeViewMatrixFromYawPitchRoll(
            target, 3.2 * robot.leg_length, 35, -20, 0, 2
        )
        proj = client.computeProjectionMatrixFOV(50, size[0] / size[1], 0.01, 20.0)
        _, _, rgba, _, _ = client.getCameraImage(
            size[0],
            size[1],
            view,
            proj,
            lightDirection=[1.0, 1.0, 2.0],
            shadow=1,
            renderer=client.ER_TINY_RENDERER,
        )
    finally:
        client.disconnect()
    image = np.asarray(rgba, dtype=np.uint8).reshape(size[1], size[0], 4)[..., :3]
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS))
    parser.add_argument("--gaits", nargs="+", default=list(GAITS))
    parser.add_argument("--no-pictures", action="store_true")
    parser.add_argument("--push-tolerance", action="store_true")
    parser.add_argument(
        "--bisections", type=int, default=7, help="--push-tolerance: bisections of the push"
    )
    parser.add_argument("--fall-rates", action="store_true")
    parser.add_argument("--seeds", type=int, default=40, help="--fall-rates: seeds per arm")
    parser.add_argument("--workers", type=int, default=2, help="--fall-rates: processes")
    parser.add_argument(
        "--mu-sigma", type=float, default=0.0, help="--fall-rates: uncertainty.mu_sigma"
    )
    parser.add_argument(
        "--arms",
        nargs="+",
        choices=[a for a, _, _, _ in FALL_ARMS],
        help="--fall-rates: only these arms (default: all)",
    )
    args = parser.parse_args()
    if args.push_tolerance:
        _print_push_tolerance(args.robots, args.bisections)
        return
    if args.fall_rates:
        _print_fall_rates(args.robots, args.seeds, args.workers, args.arms, args.mu_sigma)
        return

    load_robot("solo12")
    plan_motion(load_config("solo12_trot"), "nominal")  # imports and caches out of the timings
    print(
        "| robot | mass kg | leg m | gait | nominal s | stochastic s | whole-body s | "
        "no push, mu 0.4: done / slip % / tracking | no push, mu 0.5: done / slip % | "
        "push seed 0: done (push N) | MuJoCo, pd: stand 2 s / no push, mu 0.4: done / slip % "
        "/ tracking |"
    )
    print("|---|---:|---:|---|---:|---:|---:|---|---|---|---|")
    for name in args.robots:
        pictured = args.no_pictures
        for gait in args.gaits:
            line, pictured = _gallery_row(name, gait, pictured)
            print(line, flush=True)
    if not args.no_pictures:
        print(f"\npictures: {FIGURES}/robot_<name>.png")


def _done(t: dict) -> str:
    return "yes" if t["ok"] else ("fell" if t["fell"] else "touched")


def _stands(name: str, engine: str, duration: float = 2.0) -> str:
    """Whether ``name`` stands ``duration`` s at ``q0`` under ``pd`` (its flat scenario's gains,
    no push) in ``engine``: ``yes``, ``fell`` or ``touched``."""
    robot = load_robot(name)
    plan = standing_plan(robot, n_intervals=round(duration / 0.01))
    scenario = scenario_for("stand", "flat", name).with_(push_sigma=0.0, engine=engine)
    m = run_trial(plan, scenario, seed=0).metrics
    return _done({"ok": not m["fell"] and not m["non_foot_contact"], "fell": m["fell"]})


def _gallery_row(name: str, gait: str, pictured: bool) -> tuple[str, bool]:
    """One row of the gallery table (and the robot's picture, once); whether it is pictured."""
    robot = load_robot(name)
    config = load_config(f"{name}_{gait}")
    nominal, t_nom = _timed(config, "nominal", False)
    stochastic, t_sto = _timed(config, "stochastic", False)
    whole, t_wb = _timed(config, "stochastic", True)
    if not whole.plan.has_whole_body:
        status = {k: v.status.value for k, v in whole.stages.items()}
        cells = f"no whole-body plan ({whole.scp.status.value}, {status}) | | | |"
    else:
        plan = whole.plan
        with _bullet_to_stderr():
            low = _trial(plan, name, push_sigma=0.0)
            high = _trial(plan, name, push_sigma=0.0, friction=plan.mu)
            pushed = _trial(plan, name)
        mujoco = _trial(plan, name, push_sigma=0.0, engine="mujoco")
        cells = (
            f"{_done(low)} / {low['slip']:.2f} / {low['tracking']:.3g} | "
            f"{_done(high)} / {high['slip']:.2f} | {_done(pushed)} ({pushed['push']:.0f}) | "
            f"{_stands(name, 'mujoco')} / {_done(mujoco)} / {mujoco['slip']:.2f} / "
            f"{mujoco['tracking']:.3g}"
        )
        if not pictured:
            with _bullet_to_stderr():
                picture(plan, name, FIGURES / f"robot_{name}.png")
            pictured = True
    flags = ", ".join(
        f"{label} {o.scp.status.value}"
        for label, o in (("nominal", nominal), ("stochastic", stochastic), ("wb", whole))
        if not o.converged
    )
    flags = f" ({flags})" if flags else ""
    line = (
        f"| {name} | {robot.mass:.1f} | {robot.leg_length:.3f} | {gait}{flags} | "
        f"{t_nom:.2f} | {t_sto:.2f} | {t_wb:.1f} | {cells} |"
    )
    return line, pictured


if __name__ == "__main__":
    main()
