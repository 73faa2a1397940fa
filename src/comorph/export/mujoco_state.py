"""comorph's coordinates in a MuJoCo model written by mjcf_export, and back.

- A floating base: comorph's x, y, z are the free joint's position and yaw, pitch, roll
  (R_WB = Rz Ry Rx) its quaternion (w, x, y, z). MuJoCo's free-joint velocity is the base origin's
  linear velocity in world, so it is (x', y', z') as is, and the angular velocity in base axes,
  omega = B(pitch, roll) (yaw', pitch', roll') (checked against mj_integratePos in the tests).
- Joints are hinges or slides (prismatic) with one qpos and one dof each; a folded mimic joint is
  set from its master (q = multiplier q_master + offset), which an equality keeps it at (their addresses differ once a free joint
  takes seven qpos and six dofs).
- A four-bar adds two hinges: the crank's angle is comorph's servo angle, the coupler's closes
  the loop, found from MuJoCo's own kinematics so that the coupler tip meets the rocker point.
  Their velocities follow from the loop: the crank turns at h . qd, the coupler at whatever keeps
  the two loop sites together.
So MuJoCo's velocity is qvel = T(q) qd for a matrix T of comorph's state, and generalised forces
map back as tau_comorph = T^T tau_mujoco (virtual work).
"""

from __future__ import annotations

import mujoco
import numpy as np

from comorph.export.mjcf_export import (
    FREE_JOINT,
    coupler_joint,
    crank_joint,
    loop_sites,
)
from comorph.model.robot import Robot
from comorph.model.spatial import rotation_quaternion, rotation_rpy, rpy_rotation


def base_rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """R_WB = Rz(yaw) Ry(pitch) Rx(roll), comorph's base orientation."""
    return rpy_rotation(np.rad2deg([roll, pitch, yaw]))


def angular_rate_map(pitch: float, roll: float) -> np.ndarray:
    """B with omega (base axes) = B (yaw', pitch', roll') for Z-Y-X angles."""
    sp, cp, sr, cr = np.sin(pitch), np.cos(pitch), np.sin(roll), np.cos(roll)
    return np.array([[-sp, 0.0, 1.0], [sr * cp, cr, 0.0], [cr * cp, -sr, 0.0]])


def wrap_near(angle: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """angle + 2 pi k closest to reference."""
    return reference + np.mod(angle - reference + np.pi, 2 * np.pi) - np.pi


class MujocoCoordinates:
    """Index maps and state conversions between comorph's q, qd and a MuJoCo model of one design."""

    def __init__(self, model: mujoco.MjModel, robot: Robot, design: np.ndarray):
        self.model, self.robot, self.design = model, robot, np.asarray(design, dtype=float)
        self._data = mujoco.MjData(model)  # scratch, for kinematics

        def joint(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

        ids = [joint(name) for name in robot.coordinate_joint_names]
        self.joint_qpos = np.array([model.jnt_qposadr[i] for i in ids], dtype=int)
        self.joint_dof = np.array([model.jnt_dofadr[i] for i in ids], dtype=int)
        # A folded mimic joint is a MuJoCo joint held by an equality to its master: set it with it.
        mimic_ids = [joint(robot.joint_names[i]) for i in robot.mimic_links]
        self.mimic_qpos = np.array([model.jnt_qposadr[i] for i in mimic_ids], dtype=int)
        self.mimic_dof = np.array([model.jnt_dofadr[i] for i in mimic_ids], dtype=int)
        self.mimic_master = np.array([robot.link_coordinate[i] for i in robot.mimic_links], dtype=int)
        self.mimic_multiplier = np.array([robot.link_multiplier[i] for i in robot.mimic_links])
        self.mimic_offset = np.array([robot.link_offset[i] for i in robot.mimic_links])
        self.free_qpos = self.free_dof = None
        if robot.floating:
            free = joint(FREE_JOINT)
            self.free_qpos, self.free_dof = int(model.jnt_qposadr[free]), int(model.jnt_dofadr[free])
        names = [robot.actuator_names[k] for k in robot.fourbar_indices]
        self.crank_qpos = np.array([model.jnt_qposadr[joint(crank_joint(n))] for n in names], dtype=int)
        self.crank_dof = np.array([model.jnt_dofadr[joint(crank_joint(n))] for n in names], dtype=int)
        self.coupler_qpos = np.array([model.jnt_qposadr[joint(coupler_joint(n))] for n in names], dtype=int)
        self.coupler_dof = np.array([model.jnt_dofadr[joint(coupler_joint(n))] for n in names], dtype=int)
        self._coupler_axis = [model.jnt_axis[joint(coupler_joint(n))].copy() for n in names]
        self._coupler_body = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, coupler_joint(n)) for n in names]
        self.loop_site_ids = [tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in loop_sites(n)) for n in names]

    # ---- positions ----------------------------------------------------------------------

    def qpos(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo's qpos of comorph's q, with every four-bar closed on comorph's branch."""
        robot, model, data = self.robot, self.model, self._data
        q = np.asarray(q, dtype=float)
        qpos = model.qpos0.copy()
        if robot.floating:
            qpos[self.free_qpos : self.free_qpos + 3] = q[:3]
            qpos[self.free_qpos + 3 : self.free_qpos + 7] = rotation_quaternion(base_rotation(*q[3:6]))
        qpos[self.joint_qpos] = q[robot.n_base :]
        qpos[self.mimic_qpos] = self.mimic_multiplier * q[self.mimic_master] + self.mimic_offset
        if robot.fourbar_indices:
            qpos[self.crank_qpos] = robot.servo_angles(q, self.design).full().ravel()
            qpos[self.coupler_qpos] = 0.0
            data.qpos[:] = qpos
            mujoco.mj_kinematics(model, data)
            for k, (tip, rocker) in enumerate(self.loop_site_ids):
                # The rocker point seen from the coupler at angle 0: turn the tip onto it about the axis.
                body = self._coupler_body[k]
                R, origin = data.xmat[body].reshape(3, 3), data.xpos[body]
                target = R.T @ (data.site_xpos[rocker] - origin)
                qpos[self.coupler_qpos[k]] = _angle_about(self._coupler_axis[k], model.site_pos[tip], target)
        return qpos

    def q(self, qpos: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """comorph's q of MuJoCo's qpos; the base angles are taken nearest to `reference`'s."""
        robot = self.robot
        q = np.empty(robot.nq)
        if robot.floating:
            q[:3] = qpos[self.free_qpos : self.free_qpos + 3]
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, qpos[self.free_qpos + 3 : self.free_qpos + 7])
            roll, pitch, yaw = rotation_rpy(R.reshape(3, 3))
            q[3:6] = wrap_near(np.array([yaw, pitch, roll]), np.asarray(reference[3:6], dtype=float))
        q[robot.n_base :] = qpos[self.joint_qpos]
        return q

    def loop_gaps(self, data: mujoco.MjData) -> np.ndarray:
        """|coupler tip - rocker point| of every four-bar at data's current kinematics (m)."""
        return np.array([np.linalg.norm(data.site_xpos[tip] - data.site_xpos[rocker]) for tip, rocker in self.loop_site_ids])

    # ---- velocities ---------------------------------------------------------------------

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """T (model.nv x robot.nv) with qvel = T qd at q."""
        robot, model, data = self.robot, self.model, self._data
        T = np.zeros((model.nv, robot.nv))
        if robot.floating:
            T[self.free_dof : self.free_dof + 3, 0:3] = np.eye(3)
            T[self.free_dof + 3 : self.free_dof + 6, 3:6] = angular_rate_map(q[4], q[5])
        T[self.joint_dof, np.arange(robot.n_base, robot.nv)] = 1.0
        T[self.mimic_dof, self.mimic_master] = self.mimic_multiplier
        if robot.fourbar_indices:
            moment_arms = robot.moment_arms(q, self.design).full()
            T[self.crank_dof] = moment_arms[:, robot.fourbar_indices].T  # servo rate = h . qd
            data.qpos[:] = self.qpos(q)
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            for k, (tip, rocker) in enumerate(self.loop_site_ids):
                jacobian = np.zeros((3, model.nv))
                other = np.zeros((3, model.nv))
                mujoco.mj_jacSite(model, data, jacobian, None, tip)
                mujoco.mj_jacSite(model, data, other, None, rocker)
                gap = jacobian - other  # d(tip - rocker)/d qvel, which must stay zero
                coupler = self.coupler_dof[k]
                rest = gap.copy()
                rest[:, coupler] = 0.0
                T[coupler] = np.linalg.lstsq(gap[:, [coupler]], -rest @ T, rcond=None)[0][0]
        return T

    def qvel(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.velocity_map(q) @ np.asarray(qd, dtype=float)


def _angle_about(axis: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    """The turn about `axis` that takes `start`'s direction in the plane normal to it onto `end`'s."""
    axis = axis / np.linalg.norm(axis)
    a = start - (start @ axis) * axis
    b = end - (end @ axis) * axis
    return float(np.arctan2(axis @ np.cross(a, b), a @ b))
