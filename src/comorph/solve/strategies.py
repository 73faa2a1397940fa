"""Strategies choose which variables to pin and how to change them each iteration (Algorithm 1, line 3)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from comorph.errors import ComorphError
from comorph.problem.problem import CoDesignProblem
from comorph.solve.edit_step import EditRequest
from comorph.solve.minimax import Minimax
from comorph.solve.objective_step import ObjectiveDescent, objective_name
from comorph.solve.options import EditMode, ForceStrategy, ObjectiveOptions, effort_text
from comorph.spec import ObjectiveKind


@dataclass(frozen=True)
class ForceDriven:
    """Pin the peak actuator force over the whole motion and ask for `rate` less of it."""

    rate: float = 0.01
    pin_design: bool = False

    def request(self, problem: CoDesignProblem, x: np.ndarray) -> EditRequest:
        # The paper's rule pins a force variable: the largest at the nodes (on the Hermite curve the
        # peak can lie between them, where no variable is; the minimax strategy lowers that one).
        forces = np.abs(problem.layout.tau(x))
        frame, actuator = (int(k) for k in np.unravel_index(np.argmax(forces), forces.shape))
        peak = float(forces[frame, actuator])
        index = problem.layout.tau_index[frame, actuator]
        pinned, delta = [index], [-self.rate * x[index]]
        if self.pin_design:
            pinned += list(problem.layout.design_index)
            delta += [0.0] * problem.layout.n_design
        name, unit = problem.robot.actuator_names[actuator], problem.robot.actuators[actuator].unit
        description = f"{name}'s {effort_text(peak, unit)} at frame {frame} {self.rate:.0%} lower (the peak)"
        return EditRequest(np.array(pinned), np.array(delta), description)


@dataclass(frozen=True)
class ParameterDriven:
    """Change one named design parameter by `delta` (SI units) each iteration."""

    parameter: str
    delta: float

    def request(self, problem: CoDesignProblem, x: np.ndarray) -> EditRequest:
        request = EditRequest.for_parameter(problem, self.parameter, self.delta)
        index = int(request.pinned[0])
        bound = problem.robot.design_upper[index] if self.delta > 0 else problem.robot.design_lower[index]
        room = abs(bound - x[index])
        if room < abs(self.delta):
            request = dataclasses.replace(request, description=request.description + f" (its {'upper' if self.delta > 0 else 'lower'} bound {1000 * bound:g} mm is {1000 * room:.3g} mm away)")
        return request


def make_strategy(mode: EditMode, problem: CoDesignProblem, parameter: str | None = None, delta: float | None = None, rate: float = 0.01, strategy: ForceStrategy = ForceStrategy.PAPER, objective: ObjectiveOptions | None = None):
    """The strategy of a mode: a parameter edit, or (force and motion modes) the peak lowered by
    minimax or the paper's rule, or any other objective (or bounds) by its descent step."""
    if mode is EditMode.PARAMETER:
        names = problem.robot.parameter_names
        if parameter is None or delta is None:
            raise ComorphError("--mode param needs --param NAME and --delta VALUE (SI units, e.g. --delta 0.001 for +1 mm)")
        if parameter not in names:
            raise ComorphError(f"--param: unknown design parameter '{parameter}'; use one of {names}")
        return ParameterDriven(parameter, delta)
    if not 0.0 < rate < 1.0:
        raise ComorphError(f"--rate: {rate} is not a fraction in (0, 1); use e.g. 0.01 for -1 % per step")
    if objective is not None and not objective.is_plain_peak:
        if strategy is ForceStrategy.PAPER:
            raise ComorphError(f"--strategy paper pins the single peak force; the {objective_name(problem, objective.kind)} (or bounds) is lowered by its own step: drop --strategy paper")
        if mode is EditMode.MOTION and objective.kind is ObjectiveKind.MASS:
            raise ComorphError("objective.kind: the total mass depends on the design only, which --mode motion pins; use --mode force, or another objective")
        return ObjectiveDescent(objective, rate=rate, pin_design=mode is EditMode.MOTION)
    if strategy is ForceStrategy.MINIMAX:
        return Minimax(rate=rate, pin_design=mode is EditMode.MOTION)
    return ForceDriven(rate=rate, pin_design=mode is EditMode.MOTION)
