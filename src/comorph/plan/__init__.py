"""Motion plans: end-effector targets over frames, finite differences, and the initial motion by IK."""

from comorph.plan.inverse_kinematics import inverse_kinematics
from comorph.plan.motion_plan import MotionPlan, finite_difference_stencils, plan_from_spec

__all__ = ["MotionPlan", "finite_difference_stencils", "inverse_kinematics", "plan_from_spec"]
