"""Small rigid-body helpers for CasADi SX (and numbers): rotations, cross products, inertia."""

from __future__ import annotations

import casadi as ca
import numpy as np


def skew(v):
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def rotation_about_axis(axis: np.ndarray, angle):
    """Rodrigues' formula for a unit axis given as numbers and an (SX) angle."""
    k = skew(ca.DM(axis))
    return ca.DM.eye(3) + ca.sin(angle) * k + (1 - ca.cos(angle)) * (k @ k)


def box_inertia_about_com(mass, length, width, height):
    """Rotational inertia of a box whose long side (length) is along x."""
    return ca.diag(
        ca.vertcat(
            mass * (width**2 + height**2) / 12,
            mass * (length**2 + height**2) / 12,
            mass * (length**2 + width**2) / 12,
        )
    )


def inertia_about_origin(masses):
    """Combine bodies [(mass, com, I_com)] rigidly fixed in one frame.

    Returns (total mass, first moment h = sum m c, rotational inertia about the frame origin),
    the three quantities the Newton-Euler equations about a body-fixed point need.
    """
    total = 0
    first_moment = ca.SX.zeros(3)
    inertia = ca.SX.zeros(3, 3)
    for mass, com, inertia_com in masses:
        total = total + mass
        first_moment = first_moment + mass * com
        inertia = inertia + inertia_com + mass * (ca.dot(com, com) * ca.SX.eye(3) - com @ com.T)
    return total, first_moment, inertia
