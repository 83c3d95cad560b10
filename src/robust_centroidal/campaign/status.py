"""Progress of the campaigns in a store: per-cell counts, and a table of them for a terminal."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .store import DEFAULT_CONTROLLER, DEFAULT_ENGINE, CampaignStore, database_errors
from .sweep import point_label, stored_points

_STATUS_KEYS = ("ok", "fell", "error")
_LABELS = ("gait", "planner", "controller", "scenario", "point", "engine")


def spec_controllers(spec: dict[str, Any], planner: str | None = None) -> list[str]:
    """Controller names of a stored spec (``[pd]`` for specs without a controller axis); with
    ``planner``: those that run with that planner."""
    items = spec.get("controllers") or [DEFAULT_CONTROLLER]
    out = []
    for c in items:
        if not isinstance(c, dict):
            out.append(str(c))
        elif planner is None or c.get("planners") is None or planner in c["planners"]:
            out.append(c["name"])
    return out


def swept_fields(spec: dict[str, Any]) -> list[str]:
    """The swept field paths of a stored spec, in order, each once (``[]``: no sweep)."""
    fields: dict[str, None] = {}
    for group in spec.get("sweep") or []:
        fields.update(dict.fromkeys(k for k in group if k not in ("mode", "gaits")))
    return list(fields)


def _cell(labels: dict[str, str], row: dict[str, Any], trials: int) -> dict[str, Any]:
    done = int(row.get("done") or 0)
    cell: dict[str, Any] = dict(labels)
    cell.update({k: int(row.get(k) or 0) for k in _STATUS_KEYS})
    cell.update(
        trials=trials,
        done=done,
        missing=max(trials - done, 0),
        mean_slippage=row.get("mean_slippage"),
        mean_tracking_cost=row.get("mean_tracking_cost"),
        runtime_s=float(row.get("runtime_s") or 0.0),
    )
    return cell


def spec_engines(spec: dict[str, Any]) -> list[str]:
    """The engines of a stored spec (``[pybullet]`` for specs stored before engines existed)."""
    return list(spec.get("engines") or [DEFAULT_ENGINE])


def _cells(store: CampaignStore, campaign: dict[str, Any]) -> list[dict[str, Any]]:
    """One dict per (gait, point, planner, controller, scenario, engine) of the stored spec
    (the order of :meth:`~.spec.CampaignSpec.cells`), with counts and means."""
    spec = campaign["spec"]
    trials = int(spec["trials"])
    counts = store.cell_counts(campaign["name"], by_point=True, by_engine=True)
    planners = [p["name"] for p in spec["planners"]]
    cells = []
    for gait in spec["gait_names"]:
        for point in stored_points(spec, gait):
            for planner in planners:
                for controller in spec_controllers(spec, planner):
                    for scenario in spec["scenarios"]:
                        for engine in spec_engines(spec):
                            key = (gait, planner, controller, scenario, point, engine)
                            labels = dict(zip(_LABELS, key, strict=True))
                            cells.append(_cell(labels, counts.get(key, {}), trials))
    return cells


def _totals(cells: list[dict[str, Any]]) -> dict[str, int]:
    keys = ("trials", "done", "missing", *_STATUS_KEYS)
    return {k: sum(c[k] for c in cells) for k in keys}


def campaign_status(db_path: str | Path) -> dict[str, Any]:
    """What a campaign database holds.

    Returns:
        ``{"db": path, "campaigns": [...], "plans": [...]}``; each campaign has ``name``,
        ``created``, ``updated``, ``version``, ``trials`` (per cell), ``controllers``,
        ``engines``, ``swept`` (the swept fields), ``cells`` (one dict per gait, point, planner,
        controller, scenario, engine: those labels (``point``: the sweep point's key, ``''``
        without a sweep) and ``ok``, ``fell``, ``error``, ``done``, ``missing``, ``trials``,
        ``mean_slippage``,
        ``mean_tracking_cost``, ``runtime_s``) and ``totals``. The database is opened read-only.

    Raises:
        CampaignError: the database is missing, a folder, not a database or of another schema.
    """
    path = Path(db_path)
    with CampaignStore(path, read_only=True) as store, database_errors(path):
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
                    "controllers": spec_controllers(campaign["spec"]),
                    "engines": spec_engines(campaign["spec"]),
                    "swept": swept_fields(campaign["spec"]),
                    "cells": cells,
                    "totals": _totals(cells),
                }
            )
        plans = store.plans()
    return {"db": str(path), "campaigns": campaigns, "plans": plans}


def _fmt(value: Any) -> str:
    return "-" if value is None else f"{value:.4g}"


def _table(rows: list[list[str]], n_labels: int) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = []
    for row in rows:
        pairs = enumerate(zip(row, widths, strict=True))
        cells = [c.ljust(w) if i < n_labels else c.rjust(w) for i, (c, w) in pairs]
        lines.append("  ".join(cells).rstrip())
    return lines


def format_status(status: dict[str, Any]) -> str:
    """A plain-text table of :func:`campaign_status` (one block per campaign)."""
    if not status["campaigns"]:
        return f"{status['db']}: no campaign"
    blocks = []
    counts_head = [
        "done",
        "ok",
        "fell",
        "error",
        "missing",
        "slippage",
        "tracking",
    ]
    for campaign in status["campaigns"]:
        with_controller = len(campaign["controllers"]) > 1
        labels = ["gait", "planner", *(["controller"] if with_controller else []), "scenario"]
        if campaign.get("swept"):
            labels.append("point")
        if len(campaign.get("engines", [])) > 1:
            labels.append("engine")
        t = campaign["totals"]
        title = (
            f"campaign {campaign['name']} ({status['db']}, version {campaign['version']}, "
            f"created {campaign['created']}): {t['done']}/{t['trials']} trials, {t['ok']} ok, "
            f"{t['fell']} fell, {t['error']} error, {t['missing']} missing"
        )
        rows = [labels + counts_head]
        for c in campaign["cells"]:
            counts = [str(c[k]) for k in ("done", "ok", "fell", "error", "missing")]
            means = [_fmt(c["mean_slippage"]), _fmt(c["mean_tracking_cost"])]
            names = [point_label(c[k]) if k == "point" else c[k] for k in labels]
            rows.append(names + counts + means)
        blocks.append("\n".join([title, *_table(rows, len(labels))]))
    return "\n\n".join(blocks)
