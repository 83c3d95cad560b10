"""PyBullet trials of whole-body plans (paper §4.1): world, disturbances, rollout. The
controllers (the PD law (19) ``pd``, ``wbc``) live in :mod:`robust_centroidal.control`; the
names of :mod:`.controller` are kept for older imports.

PyBullet is imported only when a trial runs.
"""

from .controller import JointReference, pd_torques, resample_plan
from .disturbance import DebrisPiece, Push, draw_debris, draw_push, trial_streams
from .rollout import TrialResult, run_trial, save_trial
from .scenario import SCENARIO_NAMES, ScenarioConfig, scenario_for
from .video import VideoConfig

__all__ = [
    "SCENARIO_NAMES",
    "DebrisPiece",
    "JointReference",
    "Push",
    "ScenarioConfig",
    "TrialResult",
    "VideoConfig",
    "draw_debris",
    "draw_push",
    "pd_torques",
    "resample_plan",
    "run_trial",
    "save_trial",
    "scenario_for",
    "trial_streams",
]
