"""Time the controllers pd and wbc side by side: per control step and per 1.65 s trial.

Usage::

    .venv/bin/python benchmarks/control.py [plan.npz] [--scenario flat|debris] [--seed 3]
        [--repeat 3] [--solvers daqp piqp] [--json] [--replay N]

``wbc`` runs once per dense QP solver of ``--solvers`` (default: DAQP, the default, and PIQP,
the reference), one after the other in this run. ``--json`` prints the figures as one JSON
object instead (keys ``wbc.step_median_us``, ``wbc.step_p90_us``, ``trial_s.<controller>``
for the default solver; ``wbc[<solver>].*`` and ``trial_s.wbc[<solver>]`` for every solver).

Without a plan file the nominal whole-body Solo12 trot (``solo12_trot``, 165 knots) is planned
first. Per step: the controller's own wall time inside a PyBullet trial, split for ``wbc`` into
the model terms (Pinocchio ``computeAllTerms``, the foot Jacobians and drifts, the policy force,
the stance set) and the QP (assembly and PIQP's solve); median, 90th percentile and maximum.
Per step also the CPU time of this process (less disturbed by other load than the wall time);
with ``--replay N`` the states of the timed trial are replayed N times through fresh
controllers and each step's least wall time is kept (a loaded machine's best estimate of the
quiet one; keys ``*.replay_median_us``, ``*.replay_p90_us``).
Per trial: the wall and CPU time of a complete ``run_trial`` (fresh PyBullet client, rollout,
metrics), best and median of the repeats. Figures measured on a loaded machine include the
other processes' load; the CPU time is less sensitive to it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numpy as np

from robust_centroidal.control import make_controller
from robust_centroidal.sim import run_trial, scenario_for


class _Timed:
    """A controller spec whose controllers record the wall time of every ``torques`` call
    (and, for ``wbc``, its own split into model terms and QP)."""

    def __init__(self, spec: Any) -> None:
        self.spec, self.name = spec, spec.name
        self.controller: Any = None
        self.step_times: list[float] = []
        self.step_cpu: list[float] = []
        #: (step, q, v, contacts) of every call and the set-up arguments: for :func:`replay`
        self.calls: list[tuple] = []
        self.setup_args: tuple = ()

    def setup(self, reference: Any, robot: Any, sim_dt: float, n_steps: int) -> Any:
        self.setup_args = (reference, robot, sim_dt, n_steps)
        self.controller = self.spec.setup(reference, robot, sim_dt, n_steps)
        if hasattr(self.controller, "profile"):
            self.controller.profile = True
        self.step_times, self.step_cpu, self.calls = [], [], []
        outer = self

        class Wrapped:
            def torques(
                self, step: int, q: np.ndarray, v: np.ndarray, contacts: np.ndarray | None = None
            ) -> np.ndarray:
                t0, c0 = time.perf_counter(), time.process_time()
                tau = outer.controller.torques(step, q, v, contacts)
                outer.step_times.append(time.perf_counter() - t0)
                outer.step_cpu.append(time.process_time() - c0)
                c = None if contacts is None else np.array(contacts)
                outer.calls.append((step, np.array(q), np.array(v), c))
                return tau

            def step_log(self) -> dict[str, np.ndarray]:
                return outer.controller.step_log()

            def trial_metrics(self) -> dict[str, Any]:
                return outer.controller.trial_metrics()

            def meta(self) -> dict[str, Any]:
                return outer.controller.meta()

        return Wrapped()

    def to_dict(self) -> dict[str, Any]:
        return self.spec.to_dict()


def replay(timed: _Timed, times: int) -> np.ndarray:
    """Wall time [s] of every step of the recorded trial, the least over ``times`` replays of
    the same states through fresh controllers (the same computations: the least time of each is
    the one least disturbed by other processes); [S]."""
    best = np.full(len(timed.calls), np.inf)
    for _ in range(times):
        ctrl = timed.spec.setup(*timed.setup_args)
        for i, (step, q, v, contacts) in enumerate(timed.calls):
            t0 = time.perf_counter()
            ctrl.torques(step, q, v, contacts)
            best[i] = min(best[i], time.perf_counter() - t0)
    return best


def _stats(label: str, seconds: np.ndarray) -> str:
    us = np.asarray(seconds) * 1e6
    return (
        f"  {label:<12} median {np.median(us):7.1f} us   p90 {np.percentile(us, 90):7.1f} us"
        f"   max {us.max():8.1f} us"
    )


def _timed_trials(
    plan, scenario, seed: int, spec: Any, repeat: int
) -> tuple[Any, _Timed, list, list]:
    """A warm-up trial, one trial with step timing, then ``repeat`` timed trials."""
    run_trial(plan, scenario, seed, controller=spec)  # warm-up: imports, caches
    timed = _Timed(spec)
    result = run_trial(plan, scenario, seed, controller=timed)
    walls, cpus = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        run_trial(plan, scenario, seed, controller=spec)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - start_cpu)
    return result, timed, walls, cpus


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("plan", nargs="?", help="whole-body plan .npz (default: plan the trot)")
    parser.add_argument("--scenario", default="flat", choices=("flat", "debris"))
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--solvers", nargs="+", default=["daqp", "piqp"])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--replay", type=int, default=0, help="replays of the trial's states (least time per step)"
    )
    args = parser.parse_args()

    if args.plan:
        from robust_centroidal.plans.file_format import load_plan

        plan, label = load_plan(args.plan, whole_body=True), args.plan
    else:
        from robust_centroidal.config.planner import load_config
        from robust_centroidal.pipeline import plan_motion

        plan, label = plan_motion(load_config("solo12_trot"), "nominal", True).plan, "solo12_trot"
    scenario = scenario_for(plan.gait_type or "trot", args.scenario, plan.robot)
    say = (lambda *a: None) if args.json else print
    say(f"plan: {label} (nominal whole-body); scenario {scenario.name}, seed {args.seed}")
    say(f"control rate {1.0 / scenario.sim_dt:.0f} Hz, {plan.n_knots} knots of {plan.dt} s")

    from robust_centroidal.control.wbc import WbcSettings

    # ``--solvers default``: the wbc's own default, without naming it (a tree without the option)
    default = getattr(WbcSettings(), "qp_solver", "default")
    arms = [("pd", "pd", None)]
    for sv in args.solvers:
        options = None if sv == "default" else {"qp_solver": sv}
        arms.append((f"wbc[{sv}]", "wbc", options))
    figures: dict[str, Any] = {}
    for label, name, options in arms:
        spec = make_controller(name, options, kp=scenario.kp, kd=scenario.kd)
        result, timed, walls, cpus = _timed_trials(plan, scenario, args.seed, spec, args.repeat)
        m = result.metrics
        say(f"\n{label}: {m['n_steps']} steps, fell={m['fell']}")
        steps = np.array(timed.step_times)
        say(_stats("step total", steps))
        say(_stats("step CPU", np.array(timed.step_cpu)))
        figures[f"trial_s.{label}"] = statistics.median(walls)
        figures[f"trial_cpu_s.{label}"] = min(cpus)
        ctrl = timed.controller
        if hasattr(ctrl, "times"):
            n = len(timed.step_times)
            say(_stats("model terms", ctrl.times[:n, 0]))
            say(_stats("QP", ctrl.times[:n, 1]))
            iters = ctrl.iterations[:n]
            say(f"  QP iterations median {np.median(iters):.0f}, max {iters.max()}")
            say(
                f"  demand_violation_rate {m['demand_violation_rate']:.3f}, "
                f"qp_failures {m['qp_failures']}"
            )
            us = steps * 1e6
            figures[f"{label}.step_median_us"] = float(np.median(us))
            figures[f"{label}.step_p90_us"] = float(np.percentile(us, 90))
            if args.replay:
                least = replay(timed, args.replay)
                say(_stats(f"least of {args.replay}", least))
                figures[f"{label}.replay_median_us"] = float(np.median(least) * 1e6)
                figures[f"{label}.replay_p90_us"] = float(np.percentile(least, 90) * 1e6)
            cpu_us = np.array(timed.step_cpu) * 1e6
            figures[f"{label}.step_cpu_median_us"] = float(np.median(cpu_us))
            figures[f"{label}.step_cpu_p90_us"] = float(np.percentile(cpu_us, 90))
            figures[f"{label}.qp_median_us"] = float(np.median(ctrl.times[:n, 1]) * 1e6)
            figures[f"{label}.model_median_us"] = float(np.median(ctrl.times[:n, 0]) * 1e6)
            if (options or {}).get("qp_solver", "default") == default:
                for key in ("step_median_us", "step_p90_us"):
                    figures[f"wbc.{key}"] = figures[f"{label}.{key}"]
                figures["trial_s.wbc"] = figures[f"trial_s.{label}"]
        say(
            f"  trial wall time: best {min(walls):.3f} s, median {statistics.median(walls):.3f} s;"
            f" CPU best {min(cpus):.3f} s ({args.repeat} runs)"
        )
    if args.json:
        print(json.dumps(figures, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
