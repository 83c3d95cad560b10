"""Contact plans: which feet touch the ground, where, and when."""

from .gaits import GAIT_TYPES, ContactPlan, GaitParams, make_contact_plan

__all__ = ["GAIT_TYPES", "ContactPlan", "GaitParams", "make_contact_plan"]
