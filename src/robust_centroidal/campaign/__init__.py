"""Monte Carlo campaigns (paper §4.1): gaits x planners x controllers x scenarios (x sweep points)
x trials, resumable.

* :mod:`.spec`: the validated campaign spec (YAML) and the trial seeds;
* :mod:`.sweep`: sweep grids (dotted fields x values), their points and point keys;
* :mod:`.store`: the SQLite store and its schema (documented there), crash-safe writes;
* :mod:`.executor`: serial, local process pool or Ray execution of trial batches;
* :mod:`.runner`: :func:`run_campaign`, planning each distinct planner config once;
* :mod:`.status`: :func:`campaign_status` and :func:`format_status`.

Example::

    from robust_centroidal.campaign import load_campaign_spec, run_campaign, campaign_status
    summary = run_campaign(load_campaign_spec("paper"), "results.sqlite", workers=2)
    print(format_status(campaign_status("results.sqlite")))
"""

from .executor import EXECUTORS, THREAD_ENV
from .runner import (
    CampaignProgress,
    CampaignSummary,
    PlanInfo,
    config_hash,
    default_planner,
    run_campaign,
    synthetic_planner,
    whole_body_available,
)
from .spec import (
    CampaignCell,
    CampaignError,
    CampaignSpec,
    ControllerArm,
    GaitSpec,
    PlannerSpec,
    load_campaign_spec,
    shipped_campaigns,
    spec_from_dict,
    trial_seed,
)
from .status import campaign_status, format_status
from .store import METRIC_NAMES, NULLABLE_METRICS, CampaignStore

__all__ = [
    "EXECUTORS",
    "METRIC_NAMES",
    "NULLABLE_METRICS",
    "THREAD_ENV",
    "CampaignCell",
    "CampaignError",
    "CampaignProgress",
    "CampaignSpec",
    "CampaignStore",
    "CampaignSummary",
    "ControllerArm",
    "GaitSpec",
    "PlanInfo",
    "PlannerSpec",
    "campaign_status",
    "config_hash",
    "default_planner",
    "format_status",
    "load_campaign_spec",
    "run_campaign",
    "shipped_campaigns",
    "spec_from_dict",
    "synthetic_planner",
    "trial_seed",
    "whole_body_available",
]
