"""The co-design problem: variable layout, residual and inequality sets, sparse Jacobians."""

from comorph.problem.layout import VariableLayout
from comorph.problem.problem import CoDesignProblem

__all__ = ["CoDesignProblem", "VariableLayout"]
