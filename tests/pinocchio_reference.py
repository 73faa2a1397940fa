"""The same robot built in Pinocchio, as an independent reference for comorph's dynamics."""

import numpy as np
import pinocchio as pin


def pinocchio_model(robot, design: np.ndarray) -> pin.Model:
    """Fixed base: the joints hang off the universe. Floating base: a free-flyer root joint
    (quaternion) carrying the base body; use `floating_state` to convert comorph's state."""
    model = pin.Model()
    model.gravity.linear = robot.gravity
    props = robot.mass_properties(design).full()
    origins = robot.joint_origins(design).full()
    root = 0
    if robot.floating:
        root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
        model.appendBodyToJoint(root, _inertia(*_base_properties(robot, design)), pin.SE3.Identity())
    joint_ids = []
    for i in range(len(robot.link_names)):
        parent = root if robot.parent[i] < 0 else joint_ids[robot.parent[i]]
        joint_id = model.addJoint(parent, pin.JointModelRevoluteUnaligned(robot.joint_axis[i]), pin.SE3(robot.joint_origin_rotation[i], origins[i]), robot.joint_names[i])
        model.appendBodyToJoint(joint_id, _inertia(props[i, 0], props[i, 1:4], props[i, 4:].reshape(3, 3)), pin.SE3.Identity())
        model.addBodyFrame(robot.link_names[i], joint_id, pin.SE3.Identity(), 0)
        joint_ids.append(joint_id)
    return model


def _base_properties(robot, design):
    import casadi as ca

    mass, first_moment, inertia = (ca.Function("b", [robot.p], [v])(design).full() for v in robot.base_mass_properties)
    return float(mass.item()), first_moment.ravel(), inertia


def _inertia(mass, first_moment, inertia_origin) -> pin.Inertia:
    com = first_moment / mass
    inertia_com = inertia_origin - mass * (com @ com * np.eye(3) - np.outer(com, com))
    return pin.Inertia(mass, com, inertia_com)


def zyx_rotation(yaw, pitch, roll) -> np.ndarray:
    cz, sz, cy, sy, cx, sx = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def floating_state(q, qd, qdd):
    """comorph's (x, y, z, yaw, pitch, roll, joints) state and its derivatives as Pinocchio's
    free-flyer (q, v, a), plus the map that takes Pinocchio's generalized forces back to comorph's.

    Body angular velocity of Z-Y-X angles: w = B(roll, pitch) [yaw', pitch', roll']."""
    yaw, pitch, roll = q[3:6]
    dyaw, dpitch, droll = qd[3:6]
    ddyaw, ddpitch, ddroll = qdd[3:6]
    R = zyx_rotation(yaw, pitch, roll)
    sp, cp, sr, cr = np.sin(pitch), np.cos(pitch), np.sin(roll), np.cos(roll)
    B = np.array([[-sp, 0, 1], [sr * cp, cr, 0], [cr * cp, -sr, 0]])
    w = B @ qd[3:6]
    dw = np.array([
        ddroll - ddyaw * sp - dyaw * dpitch * cp,
        ddpitch * cr - dpitch * droll * sr + ddyaw * sr * cp + dyaw * droll * cr * cp - dyaw * dpitch * sr * sp,
        -ddpitch * sr - dpitch * droll * cr + ddyaw * cr * cp - dyaw * droll * sr * cp - dyaw * dpitch * cr * sp,
    ])
    v_linear = R.T @ qd[:3]
    a_linear = R.T @ qdd[:3] - np.cross(w, v_linear)
    quaternion = pin.Quaternion(R).coeffs()  # x, y, z, w
    q_pin = np.concatenate([q[:3], quaternion, q[6:]])
    v_pin = np.concatenate([v_linear, w, qd[6:]])
    a_pin = np.concatenate([a_linear, dw, qdd[6:]])

    def to_comorph(tau_pin):
        return np.concatenate([R @ tau_pin[:3], B.T @ tau_pin[3:6], tau_pin[6:]])

    return q_pin, v_pin, a_pin, to_comorph
