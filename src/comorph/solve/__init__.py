"""Solvers: the edit step (QP), the retraction, strategies and the Algorithm 1 driver.

May import model/, plan/ and problem/; never record/, export/, replay/, view/ or cli/."""

from comorph.solve.edit_step import EditRequest, EditStep, Linearization, QPSolver, StepWeights, solve_edit_step
from comorph.solve.optimize import optimize
from comorph.solve.options import EditMode, ForceStrategy, IterationRecord, ObjectiveOptions, OptimizeOptions, OptimizeResult, StopReason
from comorph.solve.retraction import retract
from comorph.solve.strategies import ForceDriven, ParameterDriven

__all__ = [
    "EditMode", "EditRequest", "EditStep", "ForceDriven", "ForceStrategy", "IterationRecord", "Linearization", "ObjectiveOptions", "OptimizeOptions",
    "OptimizeResult", "ParameterDriven", "QPSolver", "StepWeights", "StopReason", "optimize", "retract", "solve_edit_step",
]
