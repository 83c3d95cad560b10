"""Benchmark of the centroidal SCP: iterations, per-iteration split and total time.

Warm: the library already imported and the robot loaded; the best of ``--repeat`` solves, the
arms of one gait run back to back in every repetition (so that load on the machine hits them
alike and the ratios stay meaningful). Arms: nominal; stochastic with exact back-off gradients
in adjoint form (the default), the same with the optimized risk allocation
(``risk_allocation: optimized``), the same with the lifted QP (the reference, ``--lifted``),
and frozen back-offs. Printed: status, iterations (warm-up + second phase), per-iteration split,
total time, cost, and the stochastic / nominal time ratios. Cold: a fresh
``robust-centroidal plan`` process end to end (imports, robot loading, SCP, file).

    python benchmarks/scp.py [--repeat 5] [--no-cold] [--lifted] [--gaits trot bound pace]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the CLI does, before numpy loads

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from robust_centroidal.config.planner import load_config  # noqa: E402
from robust_centroidal.pipeline import plan_motion  # noqa: E402

#: uncertainty overrides per gait (none: every shipped gait plans as shipped)
GAIT_UNCERTAINTY: dict[str, dict] = {}


def _with_uncertainty(config, **overrides):
    extra = dict(config.sections)
    unc = dict(extra.get("uncertainty", {}))
    unc.update(overrides)
    extra["uncertainty"] = unc
    return dataclasses.replace(config, sections=extra)


def arms(gait: str, lifted: bool) -> dict[str, tuple]:
    base = load_config(f"solo12_{gait}")
    sto = _with_uncertainty(base, **GAIT_UNCERTAINTY.get(gait, {}))
    out = {
        "nominal": (base, "nominal"),
        "exact (adjoint)": (_with_uncertainty(sto, exact_method="adjoint"), "stochastic"),
        "exact optimized": (_with_uncertainty(sto, risk_allocation="optimized"), "stochastic"),
        "frozen": (_with_uncertainty(sto, backoff_gradient="frozen"), "stochastic"),
    }
    if lifted:
        out["exact (lifted)"] = (_with_uncertainty(sto, exact_method="lifted"), "stochastic")
    return out


def warm(gait: str, repeat: int, lifted: bool) -> list[dict]:
    table = arms(gait, lifted)
    for config, mode in table.values():  # first calls: imports, robot loading, caches
        plan_motion(config, mode=mode)
    best: dict[str, object] = {}
    for _ in range(repeat):
        for name, (config, mode) in table.items():
            out = plan_motion(config, mode=mode)
            if name not in best or out.scp.solve_time_s < best[name].scp.solve_time_s:
                best[name] = out
    rows = []
    for name, out in best.items():
        r = out.scp
        split = r.timing_split()
        n = max(r.iterations, 1)
        rows.append(
            {
                "gait": gait,
                "arm": name,
                "status": r.status.value,
                "iters": r.iterations,
                "phases": r.message[r.message.find("(") + 1 : r.message.find(" back-off")]
                if "(" in r.message
                else "",
                "lin_ms": 1e3 * split["linearize_s"] / n,
                "asm_ms": 1e3 * split["assemble_s"] / n,
                "qp_ms": 1e3 * split["qp_s"] / n,
                "total_s": r.solve_time_s,
                "cost": out.ocp.cost(r.trajectory),
            }
        )
    return rows


def cold(gait: str, mode: str) -> tuple[float, int]:
    """Wall time of a fresh ``plan`` process and its exit code (1: the plan did not converge)."""
    exe = Path(sys.executable).with_name("robust-centroidal")
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["plan", "--config", f"solo12_{gait}", "--mode", mode, "--out", f"{tmp}/p.npz"]
        t0 = time.perf_counter()
        done = subprocess.run([str(exe), *cmd], capture_output=True)
        return time.perf_counter() - t0, done.returncode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-cold", action="store_true")
    parser.add_argument("--lifted", action="store_true", help="also time the lifted reference")
    parser.add_argument("--gaits", nargs="+", default=["trot", "bound"])
    args = parser.parse_args()
    rows = [row for gait in args.gaits for row in warm(gait, args.repeat, args.lifted)]
    head = (
        f"{'gait':<7}{'arm':<17}{'status':<16}{'iters':>6}  {'phases':<26}"
        f"{'lin ms/it':>10}{'asm ms/it':>10}{'qp ms/it':>10}{'total s':>9}{'cost':>16}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['gait']:<7}{r['arm']:<17}{r['status']:<16}{r['iters']:>6}  {r['phases']:<26}"
            f"{r['lin_ms']:>10.2f}{r['asm_ms']:>10.2f}{r['qp_ms']:>10.2f}{r['total_s']:>9.3f}"
            f"{r['cost']:>16.9g}"
        )
    by = {(r["gait"], r["arm"]): r for r in rows}
    print()
    for gait in args.gaits:
        nom = by[(gait, "nominal")]["total_s"]
        for arm in ("exact (adjoint)", "exact optimized", "frozen", "exact (lifted)"):
            if (gait, arm) in by:
                r = by[(gait, arm)]
                print(
                    f"{gait}: stochastic {arm} {r['total_s']:.3f} s = {r['total_s'] / nom:.2f} x "
                    f"nominal ({nom:.3f} s), {r['status']}"
                )
        u, o = by[(gait, "exact (adjoint)")], by[(gait, "exact optimized")]
        print(
            f"{gait}: optimized allocation {o['total_s'] / u['total_s']:.2f} x the uniform "
            f"exact solve ({o['iters']} vs {u['iters']} iterations), cost "
            f"{o['cost'] / u['cost'] - 1:+.2%}"
        )
        if (gait, "exact (lifted)") in by:
            a, b = by[(gait, "exact (adjoint)")], by[(gait, "exact (lifted)")]
            rel = abs(a["cost"] - b["cost"]) / abs(b["cost"])
            print(
                f"{gait}: adjoint vs lifted: {b['total_s'] / a['total_s']:.1f} x faster, "
                f"relative cost difference {rel:.1e}"
            )
    if not args.no_cold:
        print()
        for gait in args.gaits:
            for mode in ("nominal", "stochastic"):
                wall, code = cold(gait, mode)
                note = "" if code == 0 else f" (exit code {code})"
                print(
                    f"cold `robust-centroidal plan --config solo12_{gait} --mode {mode}`: "
                    f"{wall:.2f} s{note}"
                )


if __name__ == "__main__":
    main()
