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


def rpy_rotation(rpy_deg) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll), angles [roll, pitch, yaw] in degrees."""
    roll, pitch, yaw = np.deg2rad(np.asarray(rpy_deg, dtype=float))
    cz, sz, cy, sy, cx, sx = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    Rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return Rz @ Ry @ Rx


def rotation_rpy(R: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] in radians with R = Rz(yaw) Ry(pitch) Rx(roll) (the inverse of rpy_rotation)."""
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if np.hypot(R[0, 0], R[1, 0]) < 1e-12:  # gimbal lock: put all of the turn about z into yaw
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def rotation_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method, stable everywhere)."""
    trace = np.trace(R)
    if trace > max(R[0, 0], R[1, 1], R[2, 2]):
        w = 0.5 * np.sqrt(1.0 + trace)
        q = np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    return q / np.linalg.norm(q)


def inertia_about_com(mass: float, first_moment: np.ndarray, inertia_origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass, inertia about it), numeric, from the first moment and the inertia about
    the frame origin: the parallel-axis theorem back from the origin (inverse of the above)."""
    com = np.asarray(first_moment, dtype=float) / mass
    inertia_com = np.asarray(inertia_origin, dtype=float) - mass * (com @ com * np.eye(3) - np.outer(com, com))
    return com, 0.5 * (inertia_com + inertia_com.T)
