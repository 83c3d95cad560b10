"""The one plan type, :class:`~.motion.MotionPlan`, its versioned file format and its plot.

* :mod:`.motion`: :class:`~.motion.MotionPlan` (centroidal, stochastic and whole-body arrays);
* :mod:`.frozen`: the read-only arrays and records that make a plan immutable;
* :mod:`.file_format`: save / load of plan files (``.npz``) and trial files;
* :mod:`.plot`: the plan's figure (matplotlib, imported on use).
"""

from .file_format import load_plan, save_plan
from .motion import MotionPlan

__all__ = ["MotionPlan", "load_plan", "save_plan"]
