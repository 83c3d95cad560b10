"""Plan a stochastic (chance-constrained) trot of Solo12 and draw it beside the nominal one.

    python examples/plan_stochastic_trot.py [OUT_DIR]

The centroidal plans alone (no whole-body stage): about a second each. Writes
OUT_DIR/trot_stochastic.png and OUT_DIR/trot_stochastic.npz (default OUT_DIR: example_out).
RC_EXAMPLES_QUICK=1 plans one gait cycle instead of four (what CI runs).
"""

import os
import sys
from pathlib import Path

import numpy as np

import robust_centroidal as rc
from robust_centroidal.plans.plot import plot_plan

out = Path(sys.argv[1] if len(sys.argv) > 1 else "example_out")
cycles = 1 if os.environ.get("RC_EXAMPLES_QUICK") == "1" else 4

# The paper's trot (Table 2 weights, mu = 0.5, dt = 10 ms); a setting is a dotted field path
# with "__" for the dots.
nominal = rc.plan("solo12_trot", mode="nominal", whole_body=False, gait__n_steps=cycles)
stochastic = rc.plan("solo12_trot", mode="stochastic", whole_body=False, gait__n_steps=cycles)
print(nominal)
print(stochastic)

# The chance constraints (eq. 12) tighten every face of a stance foot's friction pyramid by a
# back-off from the propagated covariance (11b) of the plan's feedback policy.
backoffs = stochastic.stochastic["friction_backoffs"]  # [N, n_f, 5] in N
print(f"back-offs: shape {backoffs.shape}, largest {backoffs.max():.3f} N")
for plan in (nominal, stochastic):
    ratio = np.nanmax(plan.tangential_ratio())
    print(f"{plan.meta['mode']:>10}: max |f_t| / f_z = {ratio:.3f} (mu = {plan.mu})")

print("wrote", plot_plan(stochastic, out / "trot_stochastic.png", other=nominal))
print("wrote", rc.save_plan(stochastic, out / "trot_stochastic.npz"))
