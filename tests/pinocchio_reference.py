"""The same robot built in Pinocchio, as an independent reference for comorph's dynamics."""

import numpy as np
import pinocchio as pin


def pinocchio_model(robot, design: np.ndarray) -> pin.Model:
    model = pin.Model()
    model.gravity.linear = robot.gravity
    props = robot.mass_properties(design).full()
    origins = robot.joint_origins(design).full()
    joint_ids = []
    for i in range(robot.nq):
        parent = 0 if robot.parent[i] < 0 else joint_ids[robot.parent[i]]
        placement = pin.SE3(np.eye(3), origins[i])
        joint = pin.JointModelRevoluteUnaligned(robot.joint_axis[i])
        joint_id = model.addJoint(parent, joint, placement, robot.joint_names[i])
        mass, first_moment, inertia_origin = props[i, 0], props[i, 1:4], props[i, 4:].reshape(3, 3)
        com = first_moment / mass
        inertia_com = inertia_origin - mass * (com @ com * np.eye(3) - np.outer(com, com))
        model.appendBodyToJoint(joint_id, pin.Inertia(mass, com, inertia_com), pin.SE3.Identity())
        model.addBodyFrame(robot.link_names[i], joint_id, pin.SE3.Identity(), 0)
        joint_ids.append(joint_id)
    return model
