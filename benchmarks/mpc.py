"""Benchmark of the receding-horizon centroidal MPC in its centroidal closed loop (no simulator).

For the trot and the bound, nominal MPC on the nominal plan and stochastic MPC on the
stochastic plan, at horizons 0.3, 0.5 and 1.0 s: the closed loop runs the whole plan plus
0.3 s of final stance, with a lateral momentum push (default 0.6 kg m/s at 0.5 s) so that the
solves see real corrections. Per row: solve-time median / p95 / max (wall, and CPU time of this
process, less disturbed by other load), iterations, statuses, the per-solve split (QP, other),
and the loop's wall time. The targets of the 0.5 s horizon are printed with the ratio measured /
target.

Then the closed loop in PyBullet (``run_trial``, the paper's flat trot scenario with its push):
wall and CPU time per 1.65 s trial for ``pd``, ``wbc`` and ``mpc`` (nominal MPC on the nominal
whole-body plan, stochastic MPC on the stochastic one), with the MPC's solve statistics and the
trial's time outside the solves (simulator and whole-body QP).

With ``--qp-solvers piqp hpipm`` every QP of every solve of a loop is recorded and solved
again by each of those backends (the loop itself runs with PIQP, the reference): per backend
the median / p95 solve time and the largest cost difference from PIQP, relative.

    python benchmarks/mpc.py [--horizons 0.3 0.5 1.0] [--gaits trot bound] [--push 0.6]
                             [--modes nominal stochastic stochastic-exact] [--budget N]
                             [--trials 2] [--seed 0]     (--trials 0: no closed-loop trials)
                             [--trial-arms pd wbc mpc_nominal mpc_stochastic]
                             [--qp-solvers piqp hpipm] [--json]

``--json`` prints the figures as one JSON object instead of the tables: keys
``mpc.<gait>.<mode>.median_ms`` / ``p95_ms`` (wall time of a whole solve; at the 0.5 s horizon,
other horizons as ``mpc.<gait>.<mode>@<horizon>.*``), ``...qp.<solver>.median_ms`` /
``p95_ms`` / ``cost_rel_max`` and ``trial_s.<arm>`` of the PyBullet trials.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from collections.abc import Sequence

import numpy as np

from robust_centroidal.config.planner import load_config
from robust_centroidal.control.mpc import CentroidalMpc, solve_time_statistics
from robust_centroidal.control.mpc_loop import MomentumPush, run_closed_loop
from robust_centroidal.control.mpc_problem import MpcReference
from robust_centroidal.pipeline import plan_motion

#: Horizon 0.5 s targets (ms): median, p95 (issue 25).
TARGETS = {"nominal": (2.0, 4.0), "stochastic": (3.0, 6.0)}


class _CpuClock:
    """Wraps ``mpc.solve`` to record the CPU time of every solve."""

    def __init__(self, mpc: CentroidalMpc):
        self.times: list[float] = []
        self._solve = mpc.solve
        mpc.solve = self  # type: ignore[method-assign]

    def __call__(self, *args, **kwargs):
        t0 = time.process_time()
        out = self._solve(*args, **kwargs)
        self.times.append(time.process_time() - t0)
        return out


class _QpRecorder:
    """Records every QP the SCP of the MPC solves (with PIQP's result) while the loop runs."""

    def __init__(self) -> None:
        import robust_centroidal.centroidal.scp as scp_module

        self.records: list = []
        self._module, self._solve = scp_module, scp_module.solve_qp

        def recording(qp, settings=None, backend=None):
            res = self._solve(qp, settings, backend)
            self.records.append((qp, res))
            return res

        scp_module.solve_qp = recording

    def close(self) -> None:
        self._module.solve_qp = self._solve


def _qp_cost(qp, x) -> float:
    P = qp.P
    Px = P @ x + (P.T @ x - P.diagonal() * x if qp.P_upper else 0.0)
    return float(0.5 * x @ Px + qp.q @ x)


def compare_qp_solvers(records: list, solvers: list[str]) -> dict:
    """Solve the recorded QPs again with each backend: time and agreement with PIQP's cost."""
    from robust_centroidal.qp import QpSettings, make_backend

    out = {}
    for name in solvers:
        settings = QpSettings(solver=name, eps_abs=1e-8 if name == "hpipm" else 1e-9)
        backend = make_backend(settings)
        times, cpu, rel, failed = [], [], [], 0
        for qp, ref in records:
            c0 = time.process_time()
            res = backend.solve(qp, settings)
            cpu.append(time.process_time() - c0)
            times.append(res.solve_time_s)
            if res.status.value != "solved":
                failed += 1
                continue
            c_ref = _qp_cost(qp, ref.x)
            rel.append(abs(_qp_cost(qp, res.x) - c_ref) / max(1.0, abs(c_ref)))
        t = 1e3 * np.asarray(times)
        out[name] = {
            "median_ms": float(np.median(t)),
            "p95_ms": float(np.percentile(t, 95)),
            "cpu_median_ms": 1e3 * float(np.median(cpu)),
            "cost_rel_max": float(max(rel)) if rel else float("nan"),
            "failed": failed,
            "qps": len(records),
        }
    return out


def run(
    gait: str,
    mode: str,
    horizon: float,
    push: float,
    budget: int | None,
    plans: dict,
    qp_solvers: list[str] = (),
) -> dict:
    planner = "nominal" if mode == "nominal" else "stochastic"
    key = (gait, planner)
    if key not in plans:
        config = load_config(f"solo12_{gait}")
        out = plan_motion(config, mode=planner)
        plans[key] = (config, MpcReference.from_ocp(out.ocp, out.scp.trajectory))
    config, ref = plans[key]
    options = {
        "mode": "nominal" if mode == "nominal" else "stochastic",
        "backoff_gradient": "exact" if mode == "stochastic-exact" else "frozen",
        "horizon": horizon,
    }
    if budget is not None:
        options["max_iterations"] = budget
    mpc = CentroidalMpc(ref, options, uncertainty=config.uncertainty)
    clock = _CpuClock(mpc)
    pushes = [MomentumPush(0.5, (0.0, push, 0.0))] if push else []
    recorder = _QpRecorder() if qp_solvers else None
    t0 = time.perf_counter()
    try:
        loop = run_closed_loop(mpc, ref.X[0], ref.n_intervals * ref.dt + 0.3, pushes)
    finally:
        if recorder is not None:
            recorder.close()
    wall = time.perf_counter() - t0
    stats = mpc.statistics()
    cpu = solve_time_statistics(clock.times, [s.status for s in loop.solutions], 1.0, mode)
    qp = [sum(h.qp_s for h in s.scp.history) for s in loop.solutions if s.scp is not None]
    err = loop.X[: ref.n_intervals + 1, :3] - ref.X[:, :3]
    return {
        **stats,
        "gait": gait,
        "mode": mode,
        "horizon": horizon,
        "cpu_median_ms": cpu["median_ms"],
        "cpu_p95_ms": cpu["p95_ms"],
        "qp_ms": 1e3 * float(np.median(qp)) if qp else float("nan"),
        "iters": dict(sorted(Counter(s.iterations for s in loop.solutions).items())),
        "stale": sum(s.stale for s in loop.solutions),
        "loop_s": wall,
        "com_rms_mm": 1e3 * float(np.sqrt((err**2).sum(1).mean())),
        "qp_solvers": compare_qp_solvers(recorder.records, qp_solvers) if recorder else {},
    }


#: The closed-loop trials' arms: (label, plan's planner mode, controller, options).
TRIAL_ARMS = (
    ("pd", "nominal", "pd", None),
    ("wbc", "nominal", "wbc", None),
    ("mpc_nominal", "nominal", "mpc", {"mode": "nominal"}),
    ("mpc_stochastic", "stochastic", "mpc", {"mode": "stochastic"}),
)


def closed_loop_trials(
    repeats: int, seed: int, say=print, labels: Sequence[str] | None = None
) -> dict[str, float]:
    """Wall and CPU time per PyBullet trial of the whole-body trot for the arms of
    :data:`TRIAL_ARMS` (those of ``labels``; default all); returns ``{trial_s.<arm>: median
    wall seconds}``. Only the plans the arms track are planned."""
    from robust_centroidal.control import make_controller
    from robust_centroidal.sim import run_trial, scenario_for

    arms = [a for a in TRIAL_ARMS if labels is None or a[0] in labels]
    config = load_config("solo12_trot")
    modes = dict.fromkeys(a[1] for a in arms)
    plans = {m: plan_motion(config, mode=m, whole_body=True).plan for m in modes}
    sc = scenario_for("trot", "flat")
    duration = next(iter(plans.values())).duration
    say(
        f"\nclosed loop in PyBullet: {duration:.2f} s trot, flat, seed {seed}, "
        f"{repeats} timed trial(s) per arm after a warm-up (wall / CPU seconds per trial)"
    )
    say(
        f"{'arm':15} {'plan':10} {'wall_s':>6} {'cpu_s':>6} {'solves':>6} {'med_ms':>6} "
        f"{'p95_ms':>6} {'max_ms':>6} {'miss':>4} {'solve_s':>7} {'rest_s':>6} {'fell':>4}"
    )
    figures = {}
    for label, planner, name, options in arms:
        plan = plans[planner]
        spec = make_controller(name, options, kp=sc.kp, kd=sc.kd)
        run_trial(plan, sc, seed, controller=spec)  # warm-up: imports, caches
        walls, cpus = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            res = run_trial(plan, sc, seed, controller=spec)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        wall, cpu = float(np.median(walls)), float(np.median(cpus))
        figures[f"trial_s.{label}"] = wall
        figures[f"trial_cpu_s.{label}"] = cpu
        st = res.metrics.get("mpc")
        line = f"{label:15} {planner:10} {wall:6.2f} {cpu:6.2f} "
        if st is None:
            line += f"{'-':>6} {'-':>6} {'-':>6} {'-':>6} {'-':>4} {'-':>7} {'-':>6} "
        else:
            # the solves' total wall time is not stored; median x solves approximates it
            solve_s = st["median_ms"] * st["solves"] / 1e3
            line += (
                f"{st['solves']:6d} {st['median_ms']:6.1f} {st['p95_ms']:6.1f} "
                f"{st['max_ms']:6.1f} {st['missed_period']:4d} {solve_s:7.2f} "
                f"{wall - solve_s:6.2f} "
            )
        say(line + f"{int(res.fell):4d}")
    return figures


def _json_figures(rows: list[dict]) -> dict[str, float]:
    """The rows' figures under the keys of the module docstring."""
    out: dict[str, float] = {}
    for r in rows:
        key = f"mpc.{r['gait']}.{r['mode']}"
        if abs(r["horizon"] - 0.5) > 1e-9:
            key += f"@{r['horizon']:g}"
        for field in ("median_ms", "p95_ms", "max_ms", "cpu_median_ms", "cpu_p95_ms", "qp_ms"):
            out[f"{key}.{field}"] = r[field]
        out[f"{key}.stale"] = r["stale"]
        for name, q in r["qp_solvers"].items():
            for field, value in q.items():
                out[f"{key}.qp.{name}.{field}"] = value
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizons", type=float, nargs="+", default=[0.3, 0.5, 1.0])
    ap.add_argument("--gaits", nargs="+", default=["trot", "bound"])
    ap.add_argument("--modes", nargs="+", default=["nominal", "stochastic", "stochastic-exact"])
    ap.add_argument("--push", type=float, default=0.6, help="lateral momentum jump, kg m/s")
    ap.add_argument("--budget", type=int, default=None, help="SCP iterations per solve")
    ap.add_argument("--trials", type=int, default=2, help="timed PyBullet trials per arm")
    ap.add_argument("--seed", type=int, default=0, help="seed of the PyBullet trials")
    ap.add_argument(
        "--trial-arms",
        nargs="+",
        choices=[a[0] for a in TRIAL_ARMS],
        default=None,
        help="the arms of the PyBullet trials (default: all)",
    )
    ap.add_argument("--qp-solvers", nargs="*", default=[], help="re-solve the QPs with these")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    say = (lambda *a, **k: None) if args.json else print
    plans: dict = {}
    head = (
        f"{'gait':6} {'mode':17} {'hor':>4} {'solves':>6} {'med':>6} {'p95':>6} {'max':>6} "
        f"{'cpu_med':>7} {'cpu_p95':>7} {'qp':>5} {'miss':>4} {'nconv':>5} {'stale':>5} "
        f"{'loop_s':>6} {'rms_mm':>6}  iterations"
    )
    say(head)
    rows = []
    for gait in args.gaits:
        for mode in args.modes:
            for horizon in args.horizons:
                r = run(gait, mode, horizon, args.push, args.budget, plans, args.qp_solvers)
                rows.append(r)
                say(
                    f"{r['gait']:6} {r['mode']:17} {r['horizon']:4.1f} {r['solves']:6d} "
                    f"{r['median_ms']:6.1f} {r['p95_ms']:6.1f} {r['max_ms']:6.1f} "
                    f"{r['cpu_median_ms']:7.1f} {r['cpu_p95_ms']:7.1f} {r['qp_ms']:5.1f} "
                    f"{r['missed_period']:4d} {r['not_converged']:5d} {r['stale']:5d} "
                    f"{r['loop_s']:6.2f} {r['com_rms_mm']:6.2f}  {r['iters']}",
                    flush=True,
                )
                for name, q in r["qp_solvers"].items():
                    say(
                        f"    QP {name:8} median {q['median_ms']:6.2f} ms  p95 "
                        f"{q['p95_ms']:6.2f} ms  cpu median {q['cpu_median_ms']:6.2f} ms  "
                        f"cost vs piqp (rel) max {q['cost_rel_max']:.1e}"
                        f"  failed {q['failed']} / {q['qps']}"
                    )
    say("\nhorizon 0.5 s against the targets (ratio = measured / target; wall and CPU):")
    for r in rows:
        if abs(r["horizon"] - 0.5) > 1e-9:
            continue
        med, p95 = TARGETS["nominal" if r["mode"] == "nominal" else "stochastic"]
        say(
            f"  {r['gait']:6} {r['mode']:17} median {r['median_ms'] / med:4.2f} "
            f"(cpu {r['cpu_median_ms'] / med:4.2f})  p95 {r['p95_ms'] / p95:4.2f} "
            f"(cpu {r['cpu_p95_ms'] / p95:4.2f})"
        )
    figures = _json_figures(rows)
    if args.trials > 0:
        figures.update(closed_loop_trials(args.trials, args.seed, say, args.trial_arms))
    if args.json:
        print(json.dumps(figures, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
