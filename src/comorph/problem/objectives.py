"""The measures a run can lower or bound, with their gradients over the whole x (design included):

- `peak`: the largest |actuator force| at any force node or check point between them (N or N m),
  the paper's objective (problem/between_forces.py);
- `rms`: the root mean square of the actuator forces over the motion,
  sqrt(sum_a int F_a(t)^2 dt / (T na)), with F_a(t) linear between the force nodes (what
  `forces_at`, the exports and the replay use), so the integral is exact for it: over an
  interval of length h, h/3 (F0^2 + F0 F1 + F1^2). Each actuator counts in its own SI unit (a
  linear actuator's N, a servo's N m), as the peak compares them, so a mixed robot's rms is in
  "N or N m" like its peak: a newton and a newton metre weigh the same;
- `work`: the actuators' positive mechanical work, sum_a int max(0, F_a v_a) dt (J), v_a the
  actuator's own speed (R(q)' qd: a linear actuator's length rate, a servo's or a four-bar crank's
  angular speed; the moment-arm column is the derivative of the actuator's coordinate), by the
  composite trapezoidal rule over the force nodes (the frames, and with the Hermite curve the
  collocation points inside every interval), the speed exact there; so regenerative (negative)
  power is not credited back;
- `mass`: the robot's total mass (kg): links from their boxes or explicit masses, payloads on them
  and a floating base's body (`Robot.total_mass`), a function of the design only.

A multi-task problem: the peak is the largest over its tasks, the work their sum, the rms that of
all tasks' motions one after another (their squared-force integrals summed over the summed
durations), the mass the robot's.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
import scipy.sparse as sp

from comorph.problem.inequalities import NodeFunctionBounds

TERMS = ("peak", "rms", "work", "mass")


def linear_interpolant_gram(times: np.ndarray) -> sp.csr_matrix:
    """M with int f(t)^2 dt = f' M f for f linear between values f at `times` (hat functions'
    Gram matrix: h/3 on the diagonal of each interval's ends, h/6 between them)."""
    h = np.diff(times)
    diagonal = np.zeros(len(times))
    diagonal[:-1] += h / 3.0
    diagonal[1:] += h / 3.0
    return sp.diags([h / 6.0, diagonal, h / 6.0], [-1, 0, 1], format="csr")


def trapezoid_weights(times: np.ndarray) -> np.ndarray:
    """w with int f dt ~ w . f at `times` (composite trapezoidal rule)."""
    h = np.diff(times)
    weights = np.zeros(len(times))
    weights[:-1] += h / 2.0
    weights[1:] += h / 2.0
    return weights


class TaskMeasures:
    """The integrals of one task's motion: squared forces and actuator powers at its force nodes."""

    def __init__(self, task):
        self.task = task
        self.times = task.node_times
        self.duration = float(self.times[-1] - self.times[0])
        self.gram = linear_interpolant_gram(self.times)
        self.weights = trapezoid_weights(self.times)

    @cached_property
    def _power(self) -> tuple[ca.SX, ca.SX]:
        """(F_a (R(q, p)' qd)_a, the force symbol): every actuator's power as SX of q, qd, tau, p."""
        robot = self.task.robot
        tau = ca.SX.sym("tau", robot.na)
        return tau * (robot.moment_arm_expression.T @ robot.qd), tau

    @cached_property
    def power_set(self) -> NodeFunctionBounds:
        """The powers at every node as a NodeFunctionBounds with lower bound 0 and none above, so
        its margins and their Jacobian (through the node's stencil, its forces and the design) are
        the powers' own."""
        robot, task = self.task.robot, self.task
        power, tau = self._power
        labels = [task.transcription.node_label(n) for n in range(task.layout.nodes)]
        return NodeFunctionBounds("actuator_power", robot, task.layout, task.stencil, labels, power, tau, 0.0, np.inf, robot.actuator_names, "power")

    @cached_property
    def _power_values(self) -> ca.Function:
        """The powers alone, mapped over the nodes (no Jacobian: what every recorded point needs)."""
        robot = self.task.robot
        power, tau = self._power
        return ca.Function("actuator_power", [robot.q, robot.qd, tau, robot.p], [power]).map(len(self.times))

    def squared_force_integral(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """(sum_a int F_a^2 dt, its gradient over the task's forces (nodes, na))."""
        tau = self.task.layout.tau(x)
        weighted = self.gram @ tau
        return float(np.sum(tau * weighted)), 2.0 * weighted

    def powers(self, x: np.ndarray) -> np.ndarray:
        """(nodes, na) every actuator's power at every node (W)."""
        layout = self.task.layout
        q, qd, _ = self.task.stencil.motion(x)
        return self._power_values(q.T, qd.T, layout.tau(x).T, layout.design(x)).full().T

    def power_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """(powers (nodes, na), their Jacobian (nodes * na, size), rows node by node)."""
        values, entries = self.power_set.calc_diff(x)
        rows, cols = self.power_set.pattern
        jacobian = sp.csr_matrix((entries, (rows, cols)), shape=(self.power_set.rows, self.task.layout.size))
        return values.reshape(len(self.times), -1), jacobian

    def positive_work(self, x: np.ndarray) -> float:
        return float(self.weights @ np.maximum(self.powers(x), 0.0).sum(axis=1))


@dataclass(frozen=True)
class MeasureGradient:
    """A measure's value and its gradient over x (dense; the design columns included)."""

    value: float
    gradient: np.ndarray


class Measures:
    """The four measures of a problem (single- or multi-task) at any x, with their gradients."""

    def __init__(self, problem):
        self.problem = problem
        self.tasks = {name: TaskMeasures(task) for name, task in problem.task_problems.items()}
        robot = problem.robot
        mass = sum((m for m, _, _ in robot.link_mass_properties), ca.SX(0))
        if robot.floating:
            mass += robot.base_mass_properties[0]
        self._mass = ca.Function("total_mass", [robot.p], [mass, ca.densify(ca.jacobian(mass, robot.p))])

    @property
    def total_duration(self) -> float:
        return sum(t.duration for t in self.tasks.values())

    def values(self, x: np.ndarray) -> dict[str, float]:
        """All four measures at x: {"peak", "rms", "work", "mass"} in SI units."""
        return {name: self.value(x, name) for name in TERMS}

    def value(self, x: np.ndarray, name: str) -> float:
        if name == "peak":
            return self.problem.peak_actuator_force(x)
        if name == "rms":
            return self.rms(x).value
        if name == "work":
            return sum(t.positive_work(x) for t in self.tasks.values())
        if name == "mass":
            return float(self._mass(self.problem.layout.design(x))[0])
        raise ValueError(f"unknown measure {name!r}; use one of {TERMS}")

    def gradient(self, x: np.ndarray, name: str) -> MeasureGradient:
        """The measure and its gradient at x. The peak's and the work's are those of the piece they
        are on at x (the largest force's sign; the powers that are positive): exact wherever the
        largest force is unique and no power is zero."""
        size = self.problem.layout.size
        gradient = np.zeros(size)
        if name == "peak":
            peak = self.problem.peak(x)
            return MeasureGradient(peak.force, self.problem.peak_gradient(x, peak))
        if name == "rms":
            return self.rms(x)
        if name == "work":
            total = 0.0
            for t in self.tasks.values():
                powers, jacobian = t.power_jacobian(x)
                positive = (powers > 0.0) * t.weights[:, None]
                total += float(np.sum(positive * powers))
                gradient += jacobian.T @ positive.ravel()
            return MeasureGradient(total, gradient)
        if name == "mass":
            layout = self.problem.layout
            value, jacobian = self._mass(layout.design(x))
            gradient[layout.design_index] = np.asarray(jacobian).ravel()
            return MeasureGradient(float(value), gradient)
        raise ValueError(f"unknown measure {name!r}; use one of {TERMS}")

    def rms(self, x: np.ndarray) -> MeasureGradient:
        """sqrt(sum over tasks and actuators of int F^2 dt / (total duration * na)) and its gradient."""
        na = self.problem.robot.na
        total, gradient = 0.0, np.zeros(self.problem.layout.size)
        for t in self.tasks.values():
            integral, d_tau = t.squared_force_integral(x)
            total += integral
            gradient[t.task.layout.tau_index] += d_tau
        span = self.total_duration * na
        rms = float(np.sqrt(total / span))
        return MeasureGradient(rms, gradient / (2.0 * span * rms) if rms > 0 else gradient * 0.0)
