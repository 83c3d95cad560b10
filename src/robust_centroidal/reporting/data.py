"""Reading one campaign of a database for a report (read-only; nothing is written)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..campaign.spec import CampaignError
from ..campaign.store import CampaignStore, database_errors


@dataclass(frozen=True)
class CampaignData:
    """The rows of one campaign.

    Attributes:
        db: the database file.
        name: the campaign.
        spec: its stored spec (JSON form of :class:`~robust_centroidal.campaign.CampaignSpec`;
            empty if the ``campaigns`` table lacks it).
        trials: its ``trials`` rows as dicts, every current column present (older databases
            read as migrated: ``controller`` ``'pd'``, newer metrics ``None``).
        plans: the ``plans`` rows its trials used (matched by gait, planner and config hash).
    """

    db: Path
    name: str
    spec: dict[str, Any]
    trials: list[dict[str, Any]]
    plans: list[dict[str, Any]]


def _names(store: CampaignStore) -> list[str]:
    names = [c["name"] for c in store.campaigns()]
    return names + [n for n in store.trial_campaigns() if n not in names]


def campaign_names(db_path: str | Path) -> list[str]:
    """Campaigns of a database: those of the ``campaigns`` table, then any others with trials."""
    db = Path(db_path)
    with CampaignStore(db, read_only=True) as store, database_errors(db):
        return _names(store)


def choose_campaign(db_path: str | Path, names: list[str], campaign: str | None) -> str:
    """``campaign`` if the database has it; by default the only campaign.

    Raises:
        CampaignError: no campaign, several and none chosen, or an unknown name (listing them).
    """
    if not names:
        raise CampaignError(f"campaign database {db_path} holds no campaign")
    if campaign is None:
        if len(names) > 1:
            raise CampaignError(
                f"{db_path} holds the campaigns {', '.join(names)}: choose one (--campaign NAME)"
            )
        return names[0]
    if campaign not in names:
        raise CampaignError(f"{db_path} has no campaign {campaign!r}; it holds: {', '.join(names)}")
    return campaign


def read_campaign(db_path: str | Path, campaign: str | None = None) -> CampaignData:
    """The trials and plans of one campaign of ``db_path`` (default: its only campaign).

    Raises:
        CampaignError: the database is missing, unreadable or of another schema, the campaign
            is not in it (the message lists those that are), or it has no trials yet.
    """
    db = Path(db_path)
    with CampaignStore(db, read_only=True) as store, database_errors(db):
        name = choose_campaign(db, _names(store), campaign)
        record = store.campaign(name)
        trials = store.trials(name)
        used = {(r["gait"], r["planner"], r["config_hash"]) for r in trials}
        plans = [p for p in store.plans() if (p["gait"], p["planner"], p["config_hash"]) in used]
    if not trials:
        raise CampaignError(f"campaign {name!r} in {db} has no trials yet")
    spec = record["spec"] if record is not None else {}
    return CampaignData(db=db, name=name, spec=spec, trials=trials, plans=plans)


def read_trials(db_path: str | Path, campaign: str | None = None) -> list[dict[str, Any]]:
    """The ``trials`` rows of one campaign (see :func:`read_campaign`)."""
    return read_campaign(db_path, campaign).trials
