"""The dynamics of a motion recomputed densely by other code: Pinocchio's RNEA on the exported URDF.

Nothing here uses comorph's own equation of motion, its finite differences or its collocation. For
each sample time t of the motion curve (`problem.motion_curve(x)`, q, qd, qdd exact):

    tau_joint(t) = RNEA_pinocchio(q, v, a, f_ext) ,

with the contact forces of `problem.forces_at(x, t)` (world axes, on the feet named in the plan's
contacts, linear between nodes) as external forces. Pinocchio takes an external force per joint in
that joint's local frame, about its origin: a world force f at a foot point p (in the foot link's
frame) on joint J is (R_WJ^T f, p x R_WJ^T f). A floating base is a free-flyer root whose state is
comorph's x, y, z, yaw, pitch, roll mapped as in export/mujoco_state (orientation R = Rz Ry Rx,
angular velocity in base axes omega = B(pitch, roll) (yaw', pitch', roll'), linear velocity in base
axes); its six rows of tau are the wrench the base would need from outside (zero when the contact
forces balance the motion): their force and moment are the balance error.

Actuator forces u from the joint torques through the model's moment arms R(q) (joint torque = R u),
per sample by least squares on the joint rows, taking the component of u that R cannot see (a
redundantly actuated joint) from the planned forces: u = u_plan + pinv(R) (tau_joint - R u_plan).
Where R is square and invertible that is R^-1 tau_joint, whatever was planned.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from comorph.export.design_bodies import design_bodies
from comorph.export.mujoco_state import angular_rate_map, base_rotation
from comorph.export.urdf_export import COMORPH_NAMESPACE, urdf_text
from comorph.model.robot import Robot
from comorph.problem.problem import CoDesignProblem

DYNAMICS_SOURCE = "Pinocchio RNEA on the exported URDF"


@dataclass(frozen=True)
class DenseDynamics:
    """A motion's dynamics at sample times; comorph's coordinates (base first) and actuator order."""

    times: np.ndarray  # (T,) s
    q: np.ndarray  # (T, nq)
    qd: np.ndarray  # (T, nq)
    qdd: np.ndarray  # (T, nq)
    joint_torque: np.ndarray  # (T, nv) generalised forces the motion needs (base rows: its x, y, z, yaw, pitch, roll)
    actuator_force: np.ndarray  # (T, na) N or N m: the dense actuator force profile
    planned_force: np.ndarray  # (T, na) the optimised forces, as forces_at interpolates them
    contact_force: np.ndarray  # (T, contacts, 3) N, world axes, as forces_at interpolates them
    actuator_speed: np.ndarray  # (T, na) m/s or rad/s: R^T qd, each actuator's own rate
    actuation_residual: np.ndarray  # (T,) N m: |R u - tau_joint| on the joint rows (torque no actuator gives)
    base_force_residual: np.ndarray  # (T,) N: |force| the floating base lacks (0 for a fixed base)
    base_moment_residual: np.ndarray  # (T,) N m: |moment| about the base origin it lacks


class PinocchioTwin:
    """Pinocchio's model of one design, read from the URDF comorph exports, and comorph's state on it."""

    def __init__(self, robot: Robot, design: np.ndarray):
        self.robot = robot
        text = urdf_text(robot, design)
        self.model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer()) if robot.floating else pin.buildModelFromXML(text)
        gravity = ET.fromstring(text).find(f"{{{COMORPH_NAMESPACE}}}gravity")
        self.model.gravity.linear = np.array(gravity.get("xyz").split(), dtype=float)
        self.data = self.model.createData()
        joints = [self.model.joints[self.model.getJointId(name)] for name in robot.coordinate_joint_names]
        self.index_q = np.array([j.idx_q for j in joints], dtype=int)
        self.index_v = np.array([j.idx_v for j in joints], dtype=int)
        # A folded mimic joint is an ordinary joint to Pinocchio (its <mimic> is not read): set it
        # from its master, and fold its generalised force into the master's (virtual work).
        mimics = [self.model.joints[self.model.getJointId(robot.joint_names[i])] for i in robot.mimic_links]
        self.mimic_q = np.array([j.idx_q for j in mimics], dtype=int)
        self.mimic_v = np.array([j.idx_v for j in mimics], dtype=int)
        self.mimic_master = np.array([robot.link_coordinate[i] for i in robot.mimic_links], dtype=int)
        self.mimic_multiplier = np.array([robot.link_multiplier[i] for i in robot.mimic_links])
        self.mimic_offset = np.array([robot.link_offset[i] for i in robot.mimic_links])
        self.bodies = design_bodies(robot, design)

    def joint_of_link(self, link: str) -> int:
        """Pinocchio's joint id moving a link's frame (0, the universe, for a fixed base; the free flyer for a floating one)."""
        if link == self.bodies.base:
            return 1 if self.robot.floating else 0
        return self.model.getJointId(self.robot.joint_names[self.robot.link_names.index(link)])

    def state(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """comorph's (q, qd, qdd) as Pinocchio's (q, v, a)."""
        model, n = self.model, self.robot.n_base
        q_pin, v_pin, a_pin = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
        q_pin[self.index_q], v_pin[self.index_v], a_pin[self.index_v] = q[n:], qd[n:], qdd[n:]
        m, master = self.mimic_multiplier, self.mimic_master
        q_pin[self.mimic_q], v_pin[self.mimic_v], a_pin[self.mimic_v] = m * q[master] + self.mimic_offset, m * qd[master], m * qdd[master]
        if self.robot.floating:
            yaw, pitch, roll = q[3:6]
            R = base_rotation(yaw, pitch, roll)
            B = angular_rate_map(pitch, roll)
            rates, accelerations = qd[3:6], qdd[3:6]
            sp, cp, sr, cr = np.sin(pitch), np.cos(pitch), np.sin(roll), np.cos(roll)
            dB_dpitch = np.array([[-cp, 0.0, 0.0], [-sr * sp, 0.0, 0.0], [-cr * sp, 0.0, 0.0]])
            dB_droll = np.array([[0.0, 0.0, 0.0], [cr * cp, -sr, 0.0], [-sr * cp, -cr, 0.0]])
            omega = B @ rates
            v_linear = R.T @ qd[:3]
            q_pin[:3], q_pin[3:7] = q[:3], pin.Quaternion(R).coeffs()  # x, y, z, w
            v_pin[:3], v_pin[3:6] = v_linear, omega
            # Pinocchio's a is the time derivative of the body-frame velocity components.
            a_pin[:3] = R.T @ qdd[:3] - np.cross(omega, v_linear)
            a_pin[3:6] = B @ accelerations + (dB_dpitch * rates[1] + dB_droll * rates[2]) @ rates
        return q_pin, v_pin, a_pin

    def to_comorph(self, q: np.ndarray, tau_pin: np.ndarray) -> np.ndarray:
        """Pinocchio's generalised forces in comorph's coordinates (virtual work through the state map)."""
        n = self.robot.n_base
        tau = np.empty(self.robot.nv)
        tau[n:] = tau_pin[self.index_v]
        np.add.at(tau, self.mimic_master, self.mimic_multiplier * tau_pin[self.mimic_v])
        if self.robot.floating:
            tau[:3] = base_rotation(*q[3:6]) @ tau_pin[:3]
            tau[3:6] = angular_rate_map(q[4], q[5]).T @ tau_pin[3:6]
        return tau


def dense_dynamics(problem: CoDesignProblem, x: np.ndarray, times: np.ndarray) -> DenseDynamics:
    """x's motion at `times` (s, within the plan), its dynamics recomputed by Pinocchio (module docstring)."""
    robot, layout = problem.robot, problem.layout
    design = layout.design(x)
    times = np.asarray(times, dtype=float)
    q, qd, qdd = problem.motion_curve(x).evaluate(times)
    planned, contact_force = problem.forces_at(x, times)
    twin = PinocchioTwin(robot, design)
    model, data = twin.model, twin.data
    feet = []  # (contact column, Pinocchio joint, foot point in that joint's frame)
    for c, foot in enumerate(problem.plan.contact_names):
        point = twin.bodies.end_effectors[foot]
        feet.append((c, twin.joint_of_link(point.link), np.asarray(point.position, dtype=float)))

    T = len(times)
    joint_torque = np.empty((T, robot.nv))
    base_wrench = np.zeros((T, 6))
    for n in range(T):
        q_pin, v_pin, a_pin = twin.state(q[n], qd[n], qdd[n])
        if feet:
            pin.forwardKinematics(model, data, q_pin)
            external = pin.StdVec_Force()
            external.extend(pin.Force.Zero() for _ in range(model.njoints))
            for c, joint, point in feet:
                force = data.oMi[joint].rotation.T @ contact_force[n, c]
                external[joint] = external[joint] + pin.Force(force, np.cross(point, force))
            tau_pin = pin.rnea(model, data, q_pin, v_pin, a_pin, external)
        else:
            tau_pin = pin.rnea(model, data, q_pin, v_pin, a_pin)
        joint_torque[n] = twin.to_comorph(q[n], tau_pin)
        if robot.floating:
            base_wrench[n] = tau_pin[:6]

    moment_arms = robot.moment_arms.map(T)(q.T, design).full().reshape(robot.nv, T, robot.na).transpose(1, 0, 2)  # (T, nv, na)
    joints = slice(robot.n_base, robot.nv)
    R = moment_arms[:, joints, :]
    tau_joint = joint_torque[:, joints]
    finite = np.isfinite(R).all(axis=(1, 2))  # a four-bar past its toggle has no moment arm
    actuator_force = np.full((T, robot.na), np.nan)
    gap = tau_joint[finite] - np.einsum("tja,ta->tj", R[finite], planned[finite])
    actuator_force[finite] = planned[finite] + np.einsum("taj,tj->ta", np.linalg.pinv(R[finite]), gap)
    actuation_residual = np.full(T, np.inf)
    actuation_residual[finite] = np.linalg.norm(np.einsum("tja,ta->tj", R[finite], actuator_force[finite]) - tau_joint[finite], axis=1)
    actuator_speed = np.einsum("tva,tv->ta", np.where(np.isfinite(moment_arms), moment_arms, np.nan), qd)
    return DenseDynamics(
        times=times, q=q, qd=qd, qdd=qdd, joint_torque=joint_torque, actuator_force=actuator_force, planned_force=planned,
        contact_force=contact_force, actuator_speed=actuator_speed, actuation_residual=actuation_residual,
        base_force_residual=np.linalg.norm(base_wrench[:, :3], axis=1), base_moment_residual=np.linalg.norm(base_wrench[:, 3:], axis=1),
    )
