"""Solvers: the edit step (QP), the retraction, strategies and the Algorithm 1 driver."""

from comorph.solve.edit_step import EditRequest, EditStep, Linearization, QPSolver, StepWeights, solve_edit_step
from comorph.solve.optimize import IterationRecord, OptimizeOptions, OptimizeResult, StopReason, optimize
from comorph.solve.retraction import retract
from comorph.solve.strategies import EditMode, ForceDriven, ForceStrategy, ParameterDriven

__all__ = [
    "EditMode", "EditRequest", "ForceStrategy", "EditStep", "ForceDriven", "IterationRecord", "Linearization", "OptimizeOptions",
    "OptimizeResult", "ParameterDriven", "QPSolver", "StepWeights", "StopReason", "optimize", "retract", "solve_edit_step",
]
