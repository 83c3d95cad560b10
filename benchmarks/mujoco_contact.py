"""MuJoCo's contact settings measured: how soft each choice of (solref, solimp, impratio) makes a
standing robot sink and creep, a box creep below its friction angle, and what it does to a trot.

Usage::

    .venv/bin/python benchmarks/mujoco_contact.py [--plan wb_trot.npz] [--seeds 3 11] [--json]

For every setting: Solo12 and Go1 standing 2 s under ``pd`` (no push): the deepest sink of the
base below its start [mm] and the feet's slip [mm]; a 10 cm box on a plane tilted 5 deg below
atan(0.4): how far it creeps in 0.5 s [mm]; with ``--plan`` (a whole-body Solo12 trot), its
``flat`` trials of the given seeds under ``pd``: fell, slippage [m], tracking cost. The seeds
are the tuning seeds of the choice (docs/decisions/mujoco_contact.md); the studies use others.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from pathlib import Path

from robust_centroidal.plans.file_format import load_plan
from robust_centroidal.robot.model import load_robot
from robust_centroidal.sim import engines, run_trial, scenario_for
from robust_centroidal.sim.mujoco_engine import MujocoEngine, nominal_ground_height
from robust_centroidal.sim.mujoco_model import MujocoContact, add_floor, compile_spec, import_mujoco
from robust_centroidal.sim.synthetic import standing_plan

#: (label, settings): MuJoCo's defaults, two stiffer steps, the choice, the choice without
#: the impedance ratio.
SETTINGS = (
    ("mujoco default", MujocoContact(solref=(0.02, 1.0), solimp=(0.9, 0.95, 0.001, 0.5, 2.0))),
    ("solref 0.005", MujocoContact(solref=(0.005, 1.0), solimp=(0.9, 0.95, 0.001, 0.5, 2.0))),
    ("+ solimp 0.99", MujocoContact(solref=(0.005, 1.0), solimp=(0.99, 0.999, 0.001, 0.5, 2.0))),
    ("chosen", MujocoContact()),
    ("chosen, impratio 1", MujocoContact(impratio=1.0)),
)


def _use(contact: MujocoContact) -> None:
    """Make the trials' MuJoCo engine use ``contact``."""
    engines.ENGINES["mujoco"] = functools.partial(MujocoEngine, contact=contact)
    nominal_ground_height.cache_clear()


def _standing(name: str) -> dict[str, float]:
    robot = load_robot(name)
    plan = standing_plan(robot, n_intervals=200)
    sc = scenario_for("stand", "flat", name).with_(push_sigma=0.0, engine="mujoco")
    res = run_trial(plan, sc, seed=0)
    z = res.series["base_position"][:, 2]
    return {"sink_mm": 1e3 * float(z[0] - z.min()), "slip_mm": 1e3 * res.metrics["slippage"]}


def _box_creep(contact: MujocoContact, mu: float = 0.4, duration: float = 0.5) -> float:
    """Creep [mm] of a box on a plane 5 deg below the friction angle (gravity tilted)."""
    mujoco = import_mujoco()
    tilt = math.atan(mu) - math.radians(5.0)
    spec = mujoco.MjSpec()
    spec.option.timestep = 1e-3
    spec.option.gravity = [9.81 * math.sin(tilt), 0.0, -9.81 * math.cos(tilt)]
    spec.option.cone, spec.option.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, contact.impratio
    add_floor(spec, 0.0, mu, contact)
    body = spec.worldbody.add_body(pos=[0.0, 0.0, 0.05])
    body.add_freejoint()
    geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05] * 3, mass=1.0)
    geom.contype, geom.conaffinity, geom.condim = 1, 0, 3
    geom.solref, geom.solimp = list(contact.solref), list(contact.solimp)
    model = compile_spec(spec)
    data = mujoco.MjData(model)
    for _ in range(int(duration / 1e-3)):
        mujoco.mj_step(model, data)
    return 1e3 * float(abs(data.qpos[0]))


def _trots(plan, seeds: list[int]) -> list[dict]:
    out = []
    for seed in seeds:
        m = run_trial(plan, scenario_for("trot", "flat").with_(engine="mujoco"), seed).metrics
        out.append(
            {
                "seed": seed,
                "fell": m["fell"],
                "slippage": m["slippage"],
                "tracking": m["tracking_cost"],
            }
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", type=Path, help="whole-body Solo12 trot plan (.npz)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[3, 11])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    plan = load_plan(args.plan, whole_body=True) if args.plan else None
    rows = []
    for label, contact in SETTINGS:
        _use(contact)
        row = {
            "setting": label,
            "solref": list(contact.solref),
            "solimp": list(contact.solimp[:3]),
            "impratio": contact.impratio,
            "solo12": _standing("solo12"),
            "go1": _standing("go1"),
            "box_creep_mm": _box_creep(contact),
        }
        if plan is not None:
            row["trots"] = _trots(plan, args.seeds)
        rows.append(row)
        if not args.json:
            trots = "; ".join(
                f"seed {t['seed']}: {'FELL ' if t['fell'] else ''}slip {t['slippage']:.4f} m, "
                f"tracking {t['tracking']:.3g}"
                for t in row.get("trots", [])
            )
            print(
                f"{label}: solref {contact.solref}, solimp {contact.solimp[:3]}, impratio "
                f"{contact.impratio:g} | Solo12 stand: sink {row['solo12']['sink_mm']:.3f} mm, "
                f"slip {row['solo12']['slip_mm']:.3f} mm | Go1 stand: sink "
                f"{row['go1']['sink_mm']:.3f} mm, slip {row['go1']['slip_mm']:.3f} mm | box "
                f"creep {row['box_creep_mm']:.4f} mm | {trots}",
                flush=True,
            )
    if args.json:
        json.dump(rows, sys.stdout, indent=2, default=float)
        print()


if __name__ == "__main__":
    main()
