"""Uniform against optimized risk allocation (``uncertainty.risk_allocation``) on the shipped gaits.

For every gait the stochastic plan with each allocation (centroidal only, the shipped config
otherwise): SCP status and iterations, the final objective (``meta.cost``), the back-offs, and
`check` of the plan (``--samples`` Monte Carlo samples, seed ``--seed``): the worst per-foot
violation rate with its one-sided 95 % Clopper-Pearson bounds (family-wise over the stance
(knot, foot) pairs, as `check` prints them) against the risk, and its ratio to the risk.

Back-offs, summed over the stance (knot, foot) pairs:

* ``binding``: the back-off of the face that uses the most risk, ``Phi(-m / sd)`` largest (the
  face closest to its bound, the one whose back-off the plan pays for);
* ``all faces``: every face's recorded back-off. An optimized allocation takes the risk of the
  faces far from their bound (their back-off then rises up to their margin, at no cost), so this
  sum grows where the budget binds.
* ``at budget``: the stance pairs whose faces use at least 99 % of the risk (linearized Boole,
  ``sum_j Phi(-m_j / sigma_j)``), and ``median use``: the median share of its risk a pair uses.
  At such a pair the split is forced (``eps_j = Phi(-m_j / sigma_j)``, each face's back-off its
  whole margin), so its all-face sum is that of the mean force's margins, whatever split.

`check`'s worst rate is the largest of a foot's stance rates, each with Monte Carlo noise: where
many pairs sit at their budget it lies above the risk by about two standard errors even when the
linearization is exact. ``pooled at budget`` is the rate averaged over those pairs, with its 95 %
interval over the samples (unbiased; `check` prints it too).

``--plans FILE ...`` prints the same back-off columns for plan files (a campaign's plans)
instead of planning.

    python benchmarks/risk_allocation.py [--gaits trot bound pace] [--samples 4000] [--seed 0]
        [--set uncertainty.mu_sigma=0.05] [--json]
    python benchmarks/risk_allocation.py --plans ora_plans/*.npz

A gait is a shipped config name (``a1_trot``) or a Solo12 gait (``trot`` = ``solo12_trot``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the CLI does, before numpy loads

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402

import numpy as np  # noqa: E402

from robust_centroidal.centroidal.problem import friction_rows  # noqa: E402
from robust_centroidal.config.field_paths import config_with_settings, parse_setting  # noqa: E402
from robust_centroidal.config.planner import load_config  # noqa: E402
from robust_centroidal.pipeline import plan_motion  # noqa: E402
from robust_centroidal.plans.file_format import load_plan  # noqa: E402
from robust_centroidal.stochastic.allocation import used_risk  # noqa: E402
from robust_centroidal.stochastic.calibration import (  # noqa: E402
    BUDGET_SHARE,
    calibrate,
    closed_loop_model,
)

ALLOCATIONS = ("uniform", "optimized")


def _with_allocation(config, allocation: str):
    unc = dict(config.sections.get("uncertainty") or {})
    unc["risk_allocation"] = allocation
    return dataclasses.replace(config, sections={**config.sections, "uncertainty": unc})


def backoff_sums(plan) -> dict[str, float]:
    """Back-offs of a plan summed over its stance (knot, foot) pairs (see the module docs)."""
    st = plan.stochastic
    eta, active = np.asarray(st["friction_backoffs"]), plan.contact_active
    risk = np.asarray(st["risk_per_face"])
    sd = np.where(eta > 0, eta / -_ndtri(risk), 0.0)
    rows = friction_rows(plan.mu, np.broadcast_to(np.eye(3), active.shape + (3, 3)))
    margins = -np.einsum("kijb,kib->kij", rows, plan.forces)
    used = used_risk(margins, sd)
    most = np.argmax(used, axis=-1)
    k, i = np.nonzero(active)
    share = used.sum(axis=-1)[active] / np.asarray(st["risk_per_foot"])[i]
    return {
        "binding": float(eta[k, i, most[k, i]].sum()),
        "all_faces": float(eta[active].sum()),
        "pairs_at_budget": int(np.sum(share >= BUDGET_SHARE)),
        "median_share": float(np.median(share)),
    }


def _ndtri(p):
    from scipy.special import ndtri

    return ndtri(p)


def row(gait: str, allocation: str, sets: list[str], samples: int, seed: int) -> dict:
    name = gait if "_" in gait else f"solo12_{gait}"
    base = config_with_settings(load_config(name), [parse_setting(t) for t in sets])
    config = _with_allocation(base, allocation)
    out = plan_motion(config, mode="stochastic")
    plan = out.plan
    cal = calibrate(closed_loop_model(plan), samples, seed)
    feet = cal.foot_summaries()
    worst = max(feet, key=lambda f: f.get("worst_rate", -1.0))
    risk = float(np.max(cal.model.risk))
    return {
        "gait": gait,
        "allocation": allocation,
        "status": out.scp.status.value,
        "iterations": out.scp.iterations,
        "cost": plan.meta["cost"],
        "backoff": backoff_sums(plan),
        "risk": risk,
        "worst_rate": worst["worst_rate"],
        "worst_lower": worst["worst_lower"],
        "worst_upper": worst["worst_upper"],
        "worst_to_risk": worst["worst_rate"] / risk,
        "exceeded": bool(cal.exceeded.any()),
        "max_allocated": float(np.max(cal.model.allocated[plan.contact_active])),
        "at_budget": cal.budget_summary(),
    }


def print_plan_files(paths: list[str]) -> None:
    """The back-off columns of existing plan files (stochastic ones; nominal files skipped)."""
    print(f"{'plan':<14} {'allocation':<10} {'cost':>14} {'binding':>9} {'all faces':>10} "
          f"{'at budget':>9} {'median use':>10}  file")  # fmt: skip
    for path in paths:
        plan = load_plan(path)
        if plan.meta.get("mode") != "stochastic":
            continue
        unc = (plan.meta.get("config") or {}).get("uncertainty") or {}
        b = backoff_sums(plan)
        print(
            f"{plan.meta['config']['name']:<14} {unc.get('risk_allocation', 'uniform'):<10} "
            f"{plan.meta['cost']:>14.2f} {b['binding']:>9.1f} {b['all_faces']:>10.1f} "
            f"{b['pairs_at_budget']:>9d} {b['median_share']:>10.4f}  {path}"
        )


def _pooled(b: dict) -> str:
    """The pooled rate of the pairs at their budget and its interval, or '-' where none is."""
    if not b["pairs"]:
        return "-"
    lo, hi = b["interval"]
    return f"{b['rate']:.4f} [{lo:.4f}, {hi:.4f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gaits", nargs="+", default=["trot", "bound", "pace"])
    parser.add_argument("--samples", type=int, default=4000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--plans", nargs="+", metavar="FILE", help="plan files instead")
    args = parser.parse_args()
    if args.plans:
        print_plan_files(args.plans)
        return
    rows = [row(g, a, args.set, args.samples, args.seed) for g in args.gaits for a in ALLOCATIONS]
    if args.json:
        print(json.dumps(rows))
        return
    head = (
        f"{'gait':<6} {'allocation':<10} {'status':<10} {'it':>3} {'cost':>14} "
        f"{'binding':>9} {'all faces':>10} {'worst':>7} {'[lower,':>8} {'upper]':>7} "
        f"{'/risk':>6} {'max sum eps':>11} {'at budget':>9} {'median use':>10} "
        f"{'pooled at budget [95 %]':>24}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        b = r["backoff"]
        print(
            f"{r['gait']:<6} {r['allocation']:<10} {r['status']:<10} {r['iterations']:>3} "
            f"{r['cost']:>14.2f} {b['binding']:>9.1f} {b['all_faces']:>10.1f} "
            f"{r['worst_rate']:>7.4f} {r['worst_lower']:>8.4f} {r['worst_upper']:>7.4f} "
            f"{r['worst_to_risk']:>6.2f} {r['max_allocated']:>11.6f} "
            f"{b['pairs_at_budget']:>9d} {b['median_share']:>10.4f} {_pooled(r['at_budget']):>24}"
        )
    by = {(r["gait"], r["allocation"]): r for r in rows}
    print()
    for gait in args.gaits:
        u, o = by[gait, "uniform"], by[gait, "optimized"]
        print(
            f"{gait}: optimized / uniform: cost {o['cost'] / u['cost'] - 1:+.3%}, binding "
            f"back-off {o['backoff']['binding'] / u['backoff']['binding'] - 1:+.1%}, all-face "
            f"back-off {o['backoff']['all_faces'] / u['backoff']['all_faces'] - 1:+.1%}"
        )


if __name__ == "__main__":
    main()
