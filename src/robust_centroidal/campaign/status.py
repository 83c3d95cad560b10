"""Progress of the campaigns in a store: per-cell counts, and a table of them for a terminal."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .spec import CampaignError
from .store import CampaignStore

_STATUS_KEYS = ("ok", "fell", "error")


def _cells(store: CampaignStore, campaign: dict[str, Any]) -> list[dict[str, Any]]:
    """One dict per (gait, planner, scenario) of the stored spec, with counts and means."""
    spec = campaign["spec"]
    trials = int(spec["trials"])
    counts = store.cell_counts(campaign["name"])
    planners = [p["name"] for p in spec["planners"]]
    cells = []
    for gait in spec["gait_names"]:
        for planner in planners:
            for scenario in spec["scenarios"]:
                row = counts.get((gait, planner, scenario), {})
                done = int(row.get("done") or 0)
                cell = {"gait": gait, "planner": planner, "scenario": scenario}
                cell.update({k: int(row.get(k) or 0) for k in _STATUS_KEYS})
                cell.update(
                    trials=trials,
                    done=done,
                    missing=max(trials - done, 0),
                    mean_slippage=row.get("mean_slippage"),
                    mean_tracking_cost=row.get("mean_tracking_cost"),
                    runtime_s=float(row.get("runtime_s") or 0.0),
                )
                cells.append(cell)
    return cells


def _totals(cells: list[dict[str, Any]]) -> dict[str, int]:
    keys = ("trials", "done", "missing", *_STATUS_KEYS)
    return {k: sum(c[k] for c in cells) for k in keys}


def campaign_status(db_path: str | Path) -> dict[str, Any]:
    """What a campaign database holds.

    Returns:
        ``{"db": path, "campaigns": [...], "plans": [...]}``; each campaign has ``name``,
        ``created``, ``updated``, ``version``, ``trials`` (per cell), ``cells`` (one dict per
        gait, planner, scenario: ``ok``, ``fell``, ``error``, ``done``, ``missing``, ``trials``,
        ``mean_slippage``, ``mean_tracking_cost``, ``runtime_s``) and ``totals``.

    Raises:
        CampaignError: the database does not exist.
    """
    path = Path(db_path)
    if not path.is_file():
        raise CampaignError(f"campaign database {path} does not exist")
    with CampaignStore(path, create=False) as store:
        campaigns = []
        for campaign in store.campaigns():
            cells = _cells(store, campaign)
            campaigns.append(
                {
                    "name": campaign["name"],
                    "created": campaign["created"],
                    "updated": campaign["updated"],
                    "version": campaign["version"],
                    "trials": int(campaign["spec"]["trials"]),
                    "cells": cells,
                    "totals": _totals(cells),
                }
            )
        plans = store.plans() if store.has_table("plans") else []
    return {"db": str(path), "campaigns": campaigns, "plans": plans}


def _fmt(value: Any) -> str:
    return "-" if value is None else f"{value:.4g}"


def _table(rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for row in rows:
        pairs = enumerate(zip(row, widths, strict=True))
        cells = [c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in pairs]
        lines.append("  ".join(cells).rstrip())
    return lines


def format_status(status: dict[str, Any]) -> str:
    """A plain-text table of :func:`campaign_status` (one block per campaign)."""
    if not status["campaigns"]:
        return f"{status['db']}: no campaign"
    blocks = []
    head = [
        "gait",
        "planner",
        "scenario",
        "done",
        "ok",
        "fell",
        "error",
        "missing",
        "slippage",
        "tracking",
    ]
    for campaign in status["campaigns"]:
        t = campaign["totals"]
        title = (
            f"campaign {campaign['name']} ({status['db']}, version {campaign['version']}, "
            f"created {campaign['created']}): {t['done']}/{t['trials']} trials, {t['ok']} ok, "
            f"{t['fell']} fell, {t['error']} error, {t['missing']} missing"
        )
        rows = [head]
        for c in campaign["cells"]:
            counts = [str(c[k]) for k in ("done", "ok", "fell", "error", "missing")]
            means = [_fmt(c["mean_slippage"]), _fmt(c["mean_tracking_cost"])]
            rows.append([c["gait"], c["planner"], c["scenario"], *counts, *means])
        blocks.append("\n".join([title, *_table(rows)]))
    return "\n\n".join(blocks)
