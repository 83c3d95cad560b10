"""Benchmark of the centroidal SCP: iterations, per-iteration split and total time.

Warm: the library already imported and the robot loaded; the best of ``--repeat`` solves.
Cold: a fresh ``robust-centroidal plan`` process end to end (imports, robot loading, SCP, file).
Stochastic rows (both back-off modes, and the exact mode with the finite-horizon LQR terminal
weight ``lqr_terminal: stage``) and the stochastic / nominal time ratio are printed when the
stochastic planner is available.

    python benchmarks/scp.py [--repeat 5] [--no-cold]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from robust_centroidal.config import load_config
from robust_centroidal.pipeline import plan_motion


def warm(config_name: str, mode: str, repeat: int, **overrides) -> dict:
    config = load_config(config_name)
    if overrides:
        config = _with_uncertainty(config, **overrides)
    plan_motion(config, mode=mode)  # first call: imports, robot loading, caches
    best = None
    for _ in range(repeat):
        out = plan_motion(config, mode=mode)
        if best is None or out.scp.solve_time_s < best.scp.solve_time_s:
            best = out
    r = best.scp
    split = r.timing_split()
    n = max(r.iterations, 1)
    return {
        "config": config_name,
        "mode": mode + (f" ({', '.join(map(str, overrides.values()))})" if overrides else ""),
        "status": r.status.value,
        "iters": r.iterations,
        "defect": r.max_defect,
        "lin_ms": 1e3 * split["linearize_s"] / n,
        "asm_ms": 1e3 * split["assemble_s"] / n,
        "qp_ms": 1e3 * split["qp_s"] / n,
        "total_s": r.solve_time_s,
        "cost": r.history[-1].cost if r.history else float("nan"),
    }


def _with_uncertainty(config, **overrides):
    import dataclasses

    extra = dict(config.extra)
    unc = dict(extra.get("uncertainty", {}))
    unc.update(overrides)
    extra["uncertainty"] = unc
    return dataclasses.replace(config, extra=extra)


def cold(config_name: str, mode: str) -> float:
    exe = Path(sys.executable).with_name("robust-centroidal")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run(
            [str(exe), "plan", "--config", config_name, "--mode", mode, "--out", f"{tmp}/p.npz"],
            check=True,
            capture_output=True,
        )
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--no-cold", action="store_true")
    args = parser.parse_args()
    rows = []
    for name in ("solo12_trot", "solo12_bound"):
        rows.append(warm(name, "nominal", args.repeat))
        try:
            import robust_centroidal.stochastic  # noqa: F401
        except ImportError:
            continue
        for mode in ("exact", "frozen"):
            rows.append(warm(name, "stochastic", args.repeat, backoff_gradient=mode))
        # the finite-horizon LQR terminal weight (the shipped configs use "stationary")
        rows.append(
            warm(name, "stochastic", args.repeat, backoff_gradient="exact", lqr_terminal="stage")
        )
    head = (
        f"{'config':<14}{'mode':<27}{'status':<16}{'iters':>6}{'defect':>10}"
        f"{'lin ms/it':>10}{'asm ms/it':>10}{'qp ms/it':>10}{'total s':>9}{'cost':>14}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['config']:<14}{r['mode']:<27}{r['status']:<16}{r['iters']:>6}{r['defect']:>10.1e}"
            f"{r['lin_ms']:>10.2f}{r['asm_ms']:>10.2f}{r['qp_ms']:>10.2f}{r['total_s']:>9.3f}"
            f"{r['cost']:>14.6g}"
        )
    by = {(r["config"], r["mode"]): r["total_s"] for r in rows}
    for name in ("solo12_trot", "solo12_bound"):
        nom = by.get((name, "nominal"))
        for mode in ("exact", "frozen"):
            sto = by.get((name, f"stochastic ({mode})"))
            if nom and sto:
                print(f"{name}: stochastic ({mode}) / nominal time ratio = {sto / nom:.2f}")
    if not args.no_cold:
        for name in ("solo12_trot", "solo12_bound"):
            for mode in ("nominal", "stochastic"):
                if mode == "stochastic" and not any("stochastic" in r["mode"] for r in rows):
                    continue
                print(
                    f"cold `robust-centroidal plan --config {name} --mode {mode}`: "
                    f"{cold(name, mode):.2f} s"
                )


if __name__ == "__main__":
    main()
