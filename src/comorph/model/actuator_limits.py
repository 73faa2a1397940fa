"""The actuator-side limits of a robot, listed once: linear strokes, four-bar servo ranges and
four-bar toggle margins. The co-design problem bounds each at every frame and the inverse
kinematics keeps the initial motion inside them, both from this one list."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from comorph.model.robot import Robot


@dataclass(frozen=True)
class ActuatorLimit:
    set_name: str  # the inequality set's name in the problem
    quantity: str  # what is bounded, for messages ("length", "servo angle", ...)
    expression: ca.SX  # of robot.q and robot.p, one row per element
    lower: np.ndarray
    upper: np.ndarray
    element_names: list[str]  # the actuator of each row


def actuator_limits(robot: Robot) -> list[ActuatorLimit]:
    """Strokes (always listed, possibly empty), then servo ranges and toggle margins if the robot has four-bars."""
    linear = [robot.actuators[k] for k in robot.linear_actuator_indices]
    fourbars = [robot.actuators[k] for k in robot.fourbar_indices]
    linear_names = [robot.actuator_names[k] for k in robot.linear_actuator_indices]
    fourbar_names = [robot.actuator_names[k] for k in robot.fourbar_indices]
    limits = [ActuatorLimit("actuator_stroke", "length", robot.actuator_length_expression, _array(a.length_lower for a in linear), _array(a.length_upper for a in linear), linear_names)]
    if fourbars:
        toggle = _array(a.toggle_cosine for a in fourbars)
        limits += [
            ActuatorLimit("servo_range", "servo angle", robot.servo_angle_expression, _array(a.servo_lower for a in fourbars), _array(a.servo_upper for a in fourbars), fourbar_names),
            # |cos(alpha)| <= cos(margin): the loop closes, stays on its branch and away from the toggle.
            ActuatorLimit("fourbar_toggle_margin", "linkage (toggle margin)", robot.toggle_cosine_expression, -toggle, toggle, fourbar_names),
        ]
    return limits


def _array(values) -> np.ndarray:
    return np.array(list(values), dtype=float)
