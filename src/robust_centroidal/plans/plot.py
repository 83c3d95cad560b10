"""Figures of plans (matplotlib imported lazily, Agg backend: no display needed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .motion import MotionPlan


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (its folder created; format from the suffix), then close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return path


def _shade_contacts(ax: Any, plan: MotionPlan) -> None:
    """Shade the intervals where fewer than all feet are in contact (swing phases)."""
    n_contacts = plan.contact_active.sum(axis=1)
    t = np.arange(plan.n_knots) * plan.dt
    swing = n_contacts < plan.contact_active.shape[1]
    k = 0
    while k < len(swing):
        if swing[k]:
            k0 = k
            while k < len(swing) and swing[k]:
                k += 1
            ax.axvspan(t[k0], t[k - 1] + plan.dt, color="0.9", lw=0, zorder=0)
        else:
            k += 1


def plot_plan(plan: MotionPlan, path: str | Path, other: MotionPlan | None = None) -> Path:
    """CoM, momenta and forces against time, swing phases shaded.

    With ``other`` (the nominal plan of the same gait) stochastic plans also get their friction
    back-offs and the ||f_t|| / f_z ratio of both plans side by side (paper Fig. 4).
    """
    plt = pyplot()
    stochastic = bool(plan.stochastic)
    rows = 4 + (2 if stochastic else 0)
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.2 * rows), sharex=True)
    t = plan.time
    tk = t[:-1]
    labels = "xyz"
    for ax, data, title, unit in [
        (axes[0], plan.com, "CoM", "m"),
        (axes[1], plan.linear_momentum, "linear momentum", "kg m/s"),
        (axes[2], plan.angular_momentum, "angular momentum", "kg m²/s"),
    ]:
        _shade_contacts(ax, plan)
        for a in range(3):
            ax.plot(t, data[:, a], label=labels[a])
        ax.set_ylabel(f"{title}\n[{unit}]")
        ax.legend(loc="upper right", ncol=3, fontsize=7)
    ax = axes[3]
    _shade_contacts(ax, plan)
    for i, foot in enumerate(plan.feet):
        ax.plot(tk, plan.forces[:, i, 2], label=f"{foot} f_z")
    ax.set_ylabel("normal force\n[N]")
    ax.legend(loc="upper right", ncol=4, fontsize=7)
    if stochastic:
        ax = axes[4]
        _shade_contacts(ax, plan)
        eta = plan.stochastic.get("friction_backoffs")
        if eta is not None:
            for i, foot in enumerate(plan.feet):
                ax.plot(tk, eta[:, i, :4].max(axis=1), label=foot)
        ax.set_ylabel("friction\nback-off [N]")
        ax.legend(loc="upper left", ncol=4, fontsize=7)
        ax = axes[5]
        _shade_contacts(ax, plan)
        ax.plot(tk, np.nanmax(plan.tangential_ratio(), axis=1), label="stochastic")
        if other is not None:
            ax.plot(tk, np.nanmax(other.tangential_ratio(), axis=1), label="nominal", alpha=0.8)
        ax.axhline(plan.mu, color="k", ls="--", lw=0.8, label="μ")
        ax.set_ylabel("max ‖f_t‖/f_z")
        ax.legend(loc="upper left", ncol=3, fontsize=7)
    axes[-1].set_xlabel("time [s]")
    status = plan.meta.get("status", "?")
    fig.suptitle(f"{plan.meta.get('gait', '')} — {plan.meta.get('mode', '')} plan ({status})")
    fig.tight_layout()
    return save_figure(fig, path)
