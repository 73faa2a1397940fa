"""The parameterised robot: design parameters, links, actuators and their symbolic kinematics and dynamics."""

from comorph.model.robot import Actuator, DesignParameter, Robot, build_robot

__all__ = ["Actuator", "DesignParameter", "Robot", "build_robot"]
