"""Closed-form planar four-bar closure: the servo angle as a function of the driven joint angle.

In the plane normal to the joint axis (frame of the parent link): the servo at S turns a crank
of length b1 to C; a coupler of length b2 joins C to the rocker point P on the child link.
With D = P - S, the loop closes when |C - P| = b2, i.e. at the crank angle

    q_servo = atan2(D.v, D.u) + branch * alpha,   cos(alpha) = (b1^2 + |D|^2 - b2^2) / (2 b1 |D|),

the two signs being the two assembly branches. alpha = 0 or pi is the toggle (crank and
coupler collinear), where the branches meet and h = dq_servo/dq is unbounded; the model keeps
|cos(alpha)| below cos(toggle margin) as an inequality, which also guarantees the loop closes.
Being a closed form of q and the design, its derivatives are exact through CasADi.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def plane_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) spanning the plane normal to `axis`, with v = axis x u, so that turning u about the
    axis by an angle t gives cos(t) u + sin(t) v. u is the link's x axis unless x is the axis."""
    axis = axis / np.linalg.norm(axis)
    seed = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = seed - (seed @ axis) * axis
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def servo_angle(servo_point, rocker_point, crank_length, coupler_length, axis: np.ndarray, branch: int):
    """(servo angle, cos(alpha)) for servo and rocker points given in the parent link's frame."""
    u, v = plane_basis(axis)
    d = rocker_point - servo_point
    du, dv = ca.dot(ca.DM(u), d), ca.dot(ca.DM(v), d)
    distance = ca.sqrt(du**2 + dv**2)
    cos_alpha = (crank_length**2 + distance**2 - coupler_length**2) / (2 * crank_length * distance)
    # atan2(sqrt(1 - c^2), c) is acos(c) with a finite derivative away from c = +-1.
    alpha = ca.atan2(ca.sqrt(1 - cos_alpha**2), cos_alpha)
    return ca.atan2(dv, du) + branch * alpha, cos_alpha


def crank_tip(servo_point, angle, crank_length, axis: np.ndarray):
    """Position of the crank's tip C in the parent link's frame (for closure checks and drawing)."""
    u, v = plane_basis(axis)
    return servo_point + crank_length * (ca.cos(angle) * ca.DM(u) + ca.sin(angle) * ca.DM(v))
