"""comorph: computational co-design of robot design parameters and motion (Ha et al., IJRR 2018).

The pipeline: spec (YAML) -> model (robot) -> plan (motion) -> problem (variables, residuals,
Jacobians) -> solve (edit steps, retraction, Algorithm 1) -> results (run record, tables).
"""

__version__ = "0.1.0"

from comorph.errors import ComorphError, SpecError, SpecWarning, TaskError, fields_of_task  # noqa: E402
from comorph.model import Robot, build_robot  # noqa: E402
from comorph.plan import MotionPlan, plan_from_spec  # noqa: E402
from comorph.problem import CoDesignProblem, VariableLayout  # noqa: E402
from comorph.problem.multitask import MultiTaskProblem  # noqa: E402
from comorph.solve import (  # noqa: E402
    EditMode,
    EditRequest,
    ForceStrategy,
    OptimizeOptions,
    OptimizeResult,
    QPSolver,
    StepWeights,
    StopReason,
    optimize,
    retract,
    solve_edit_step,
)
from comorph.spec import Spec, load_spec, parse_spec  # noqa: E402


def problem_from_spec(spec: Spec) -> CoDesignProblem | MultiTaskProblem:
    """The co-design problem of a validated spec: its robot performing its task, or (a spec with
    `tasks`) one design shared by all its tasks."""
    robot = build_robot(spec)
    if not spec.multi_task:
        return CoDesignProblem(robot, plan_from_spec(spec, robot=robot))
    plans = {}
    for name in spec.task_names:
        with fields_of_task(name):
            plans[name] = plan_from_spec(spec.single_task(name), robot=robot)
    return MultiTaskProblem(robot, plans)


__all__ = [
    "CoDesignProblem", "ComorphError", "MultiTaskProblem", "EditMode", "EditRequest", "ForceStrategy", "MotionPlan", "OptimizeOptions", "OptimizeResult",
    "QPSolver", "Robot", "Spec", "SpecError", "SpecWarning", "StepWeights", "StopReason", "TaskError", "VariableLayout",
    "build_robot", "load_spec", "optimize", "parse_spec", "plan_from_spec", "problem_from_spec", "retract", "solve_edit_step",
]
