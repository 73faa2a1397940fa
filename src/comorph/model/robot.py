"""The robot model built from a spec: symbolic kinematics and dynamics in q and design p.

Everything geometric is a CasADi SX expression of the joint positions q and the design
parameters p, so derivatives with respect to link lengths and attachment points are exact.
Frame notation follows Drake: `p_WA` is point A in world, `R_WL` is link L's orientation.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from comorph.errors import SpecError
from comorph.model.fourbar import crank_tip, plane_basis, servo_angle
from comorph.model.spatial import box_inertia_about_com, inertia_about_origin, rotation_about_axis, rpy_rotation
from comorph.spec import FourBarActuatorSpec, LinearActuatorSpec, PointSpec, PrismaticActuatorSpec, Spec, coordinate_links, inertia_matrix, joint_pose_coordinates, parameter_reference


@dataclass(frozen=True)
class DesignParameter:
    name: str
    value: float
    lower: float
    upper: float
    kind: str  # "length", "attachment" or "other": where the spec uses it


@dataclass(frozen=True)
class Actuator:
    name: str
    kind: str  # "rotary", "linear", "fourbar" or "prismatic" (a linear motor along a prismatic joint)
    joint_index: int | None = None  # rotary, fourbar and prismatic: the coordinate of q it drives
    length_lower: float | None = None  # linear: body length
    length_upper: float | None = None  # linear: body length + stroke
    servo_lower: float | None = None  # fourbar: servo angle range (rad)
    servo_upper: float | None = None
    toggle_cosine: float | None = None  # fourbar: |cos(alpha)| must stay below this
    # Ratings (SI; None: not given or not applicable). Servos (rotary, fourbar): the torque-speed
    # line |torque| <= stall_torque (1 - |speed| / no_load_speed) and a torque limit; linear: the
    # top speed of its length and its peak force (prismatic: of its joint). Linear and fourbar: the least moment arm.
    stall_torque: float | None = None  # N m
    no_load_speed: float | None = None  # rad/s
    torque_limit: float | None = None  # N m
    max_speed: float | None = None  # m/s
    max_force: float | None = None  # N
    min_moment_arm: float | None = None  # m

    @property
    def unit(self) -> str:
        """A linear or prismatic actuator exerts a force (N), a servo a torque (N m)."""
        return "N" if self.exerts_force else "N m"

    @property
    def exerts_force(self) -> bool:
        return self.kind in ("linear", "prismatic")


class Robot:
    """A kinematic tree of box links on revolute and prismatic joints, driven by rotary, linear,
    four-bar and prismatic actuators.

    Immutable after construction; numeric evaluation goes through the CasADi functions
    (`inverse_dynamics`, `end_effector_positions`, `actuator_lengths`, `moment_arms`).
    """

    def __init__(self, spec: Spec):
        self.spec = spec
        self.name = spec.name
        self.parameters = _collect_parameters(spec)
        self.parameter_names = [p.name for p in self.parameters]
        self.link_names = [link.name for link in spec.links]
        self.joint_names = [link.joint.name for link in spec.links]
        self.floating = spec.base.type == "floating"
        # A floating base puts six unactuated coordinates in front of the joints:
        # x, y, z (m) then yaw, pitch, roll (rad, R_WB = Rz Ry Rx).
        self.n_base = 6 if self.floating else 0
        # Every joint has a coordinate of q except a folded mimic, which moves with another's:
        # link i's joint is at link_multiplier[i] * q[link_coordinate[i]] + link_offset[i].
        self.coordinate_joint_names = [link.joint.name for link in coordinate_links(spec)]
        coordinate_of = {name: self.n_base + k for k, name in enumerate(self.coordinate_joint_names)}
        mimics = [link.joint.mimic for link in spec.links]
        self.link_coordinate = [coordinate_of[link.joint.name if m is None else m.joint] for link, m in zip(spec.links, mimics)]
        self.link_multiplier = [1.0 if m is None else float(m.multiplier) for m in mimics]
        self.link_offset = [0.0 if m is None else float(m.offset) for m in mimics]
        self.mimic_links = [i for i, m in enumerate(mimics) if m is not None]
        self.coordinate_link = [i for i, m in enumerate(mimics) if m is None]  # the link of each joint coordinate
        self.nq = self.n_base + len(self.coordinate_joint_names)
        self.nv = self.nq
        self.np = len(self.parameters)
        self.gravity = np.array(spec.gravity, dtype=float)
        self.parent = [-1 if l.parent == spec.base.name else self.link_names.index(l.parent) for l in spec.links]
        self.joint_axis = [np.array(l.joint.axis) / np.linalg.norm(l.joint.axis) for l in spec.links]
        # Fixed rotation of each joint frame in its parent frame (URDF origin rpy): the axis above is
        # in the rotated frame, so in the parent frame it is R_origin @ axis.
        self.joint_origin_rotation = [rpy_rotation(link.joint.rpy_deg) for link in spec.links]
        self.joint_axis_in_parent = [R @ a for R, a in zip(self.joint_origin_rotation, self.joint_axis)]
        self.prismatic = [link.joint.prismatic for link in spec.links]  # per link: slides (m) rather than turns (rad)
        # Per coordinate of q: True where it is a length (base x, y, z and prismatic joints), False for an angle.
        self.coordinate_is_length = np.array(([True] * 3 + [False] * 3 if self.floating else []) + [self.prismatic[i] for i in self.coordinate_link], dtype=bool)
        self.coordinate_names = (BASE_COORDINATES if self.floating else []) + self.coordinate_joint_names
        # Bounds of every coordinate of q (base first); link_coordinate[i] is link i's joint's position in q.
        pitch = np.deg2rad(spec.base.pitch_limit_deg)
        base_lower = [-np.inf] * 4 + [-pitch, -np.inf] if self.floating else []
        base_upper = [np.inf] * 4 + [pitch, np.inf] if self.floating else []
        # Per link, SI: its joint's own range (a mimic's too, for exports), and per coordinate the bounds of q.
        self.link_joint_lower = np.array([l.joint.lower if l.joint.prismatic else np.deg2rad(l.joint.lower_deg) for l in spec.links], dtype=float)
        self.link_joint_upper = np.array([l.joint.upper if l.joint.prismatic else np.deg2rad(l.joint.upper_deg) for l in spec.links], dtype=float)
        self.joint_lower = np.array(base_lower + list(self.link_joint_lower[self.coordinate_link]), dtype=float)
        self.joint_upper = np.array(base_upper + list(self.link_joint_upper[self.coordinate_link]), dtype=float)
        self.end_effector_names = [ee.name for ee in spec.end_effectors]
        self.actuators = [_actuator(a, coordinate_of) for a in spec.actuators]
        self.actuator_names = [a.name for a in self.actuators]
        self.na = len(self.actuators)
        self.linear_actuator_indices = [k for k, a in enumerate(self.actuators) if a.kind == "linear"]
        self.fourbar_indices = [k for k, a in enumerate(self.actuators) if a.kind == "fourbar"]
        # Rate limits of q (nq,), SI, np.inf for the floating-base coordinates and where none is given.
        base_rates = [np.inf] * self.n_base
        self.joint_velocity_limit = np.array(base_rates + [_rate(l.joint, "velocity_limit") for l in coordinate_links(spec)])
        self.joint_acceleration_limit = np.array(base_rates + [_rate(l.joint, "acceleration_limit") for l in coordinate_links(spec)])
        # Actuator ratings (na,), SI, np.inf where not given or not applicable (see Actuator).
        self.stall_torque = self._rating("stall_torque")  # N m
        self.no_load_speed = self._rating("no_load_speed")  # rad/s
        self.torque_limit = self._rating("torque_limit")  # N m
        self.max_speed = self._rating("max_speed")  # m/s, linear actuators
        self.max_force = self._rating("max_force")  # N, linear actuators
        self.min_moment_arm = np.array([np.nan if a.min_moment_arm is None else a.min_moment_arm for a in self.actuators])  # m; nan for rotary

        self.q = ca.SX.sym("q", self.nq)
        self.qd = ca.SX.sym("qd", self.nv)
        self.qdd = ca.SX.sym("qdd", self.nv)
        self.p = ca.SX.sym("p", self.np)

    def _rating(self, field: str) -> np.ndarray:
        return np.array([np.inf if getattr(a, field) is None else getattr(a, field) for a in self.actuators], dtype=float)

    @property
    def effort_limit(self) -> np.ndarray:
        """(na,) bound on |tau_k| in each actuator's own unit (N m for a servo, N for a linear
        actuator): torque_limit for servos, max_force for linear actuators, np.inf where none.
        The stall torque bounds it as well, through the torque-speed line."""
        return np.where([a.exerts_force for a in self.actuators], self.max_force, self.torque_limit)

    # ---- symbolic building blocks -------------------------------------------------

    def joint_coordinate(self, link_index: int) -> ca.SX:
        """Link i's joint position: its coordinate of q, or a mimic's multiplier * q_master + offset."""
        position = self._folded(self.q, link_index)
        return position if self.link_offset[link_index] == 0.0 else position + self.link_offset[link_index]

    def _folded(self, values: ca.SX, link_index: int) -> ca.SX:
        """multiplier * values[link's coordinate]: the joint's own rate from q's, qd or qdd."""
        value = values[self.link_coordinate[link_index]]
        return value if self.link_multiplier[link_index] == 1.0 else self.link_multiplier[link_index] * value

    def joint_rotation(self, link_index: int) -> ca.SX:
        """R_PL of link i in its parent's frame: the joint's fixed origin rotation, then its turn
        (none for a prismatic joint)."""
        if self.prismatic[link_index]:
            return ca.SX(ca.DM(self.joint_origin_rotation[link_index]))
        turn = rotation_about_axis(self.joint_axis[link_index], self.joint_coordinate(link_index))
        if not any(self.spec.links[link_index].joint.rpy_deg):
            return turn  # no fixed rotation: keep the expression graph as small as before
        return ca.DM(self.joint_origin_rotation[link_index]) @ turn

    @cached_property
    def base_pose(self) -> tuple[ca.SX, ca.SX]:
        """(R_WB, p_WB) of the base frame: identity for a fixed base."""
        if not self.floating:
            return ca.SX.eye(3), ca.SX.zeros(3)
        yaw, pitch, roll = self.q[3], self.q[4], self.q[5]
        R = rotation_about_axis(np.array([0.0, 0, 1]), yaw) @ rotation_about_axis(np.array([0.0, 1, 0]), pitch) @ rotation_about_axis(np.array([1.0, 0, 0]), roll)
        return R, self.q[0:3]

    @cached_property
    def _base_motion(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """Base angular velocity, angular acceleration and linear acceleration of its origin, in
        base coordinates, and B = d(omega)/d(angle rates), from q and its derivatives."""
        R, _ = self.base_pose
        angles, rates, accelerations = self.q[3:6], self.qd[3:6], self.qdd[3:6]
        R_dot = ca.reshape(ca.jacobian(ca.vec(R), angles) @ rates, 3, 3)
        spin = R.T @ R_dot
        omega = ca.vertcat(spin[2, 1], spin[0, 2], spin[1, 0])
        alpha = ca.jacobian(omega, ca.vertcat(angles, rates)) @ ca.vertcat(rates, accelerations)
        acceleration = R.T @ (self.qdd[0:3] - ca.DM(self.gravity))
        return omega, alpha, acceleration, ca.jacobian(omega, rates)

    @cached_property
    def base_mass_properties(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(mass, first moment, inertia about the base origin) of a floating base body with payloads."""
        base = self.spec.base
        if base.inertia is None:
            bodies = [(ca.SX(base.mass), ca.SX.zeros(3), box_inertia_about_com(ca.SX(base.mass), base.length, base.width, base.height))]
        else:
            bodies = [(ca.SX(base.mass), ca.SX(ca.DM(base.com)), ca.SX(ca.DM(inertia_matrix(base.inertia))))]
        for payload in self.spec.payloads:
            if payload.link == base.name:
                bodies.append((ca.SX(payload.mass), self.local_point(base.name, payload.anchor, payload.offset), ca.SX.zeros(3, 3)))
        return inertia_about_origin(bodies)

    def scalar(self, value) -> ca.SX:
        """A spec scalar as SX: a number, or the design parameter it names (with its sign and
        constant, spec.parameter_reference)."""
        if isinstance(value, str):
            sign, name, constant = parameter_reference(value, self.parameter_names)
            parameter = self.p[self.parameter_names.index(name)]
            return parameter if (sign, constant) == (1.0, 0.0) else sign * parameter + constant
        return ca.SX(float(value))

    def link_length(self, link_name: str) -> ca.SX:
        if link_name == self.spec.base.name:
            return ca.SX(0.0)
        return self.scalar(self.spec.links[self.link_names.index(link_name)].length)

    def local_point(self, link_name: str, anchor: str, offset) -> ca.SX:
        """A point in its link's frame: the offset from the link's start or end."""
        point = ca.vertcat(*[self.scalar(v) for v in offset])
        if anchor == "end":
            point = point + ca.vertcat(self.link_length(link_name), 0, 0)
        return point

    def joint_translation(self, link_index: int) -> ca.SX:
        """r_PL, link i's origin in its parent's frame: the joint's place (anchor + offset), slid
        along its axis by q for a prismatic joint."""
        link = self.spec.links[link_index]
        origin = self.local_point(link.parent, link.joint.anchor, link.joint.offset)
        if self.prismatic[link_index]:
            origin = origin + ca.DM(self.joint_axis_in_parent[link_index]) * self.joint_coordinate(link_index)
        return origin

    @cached_property
    def _link_poses(self) -> list[tuple[ca.SX, ca.SX]]:
        """(R_WL, p_WL) of every link frame, as SX in q and p."""
        poses = []
        for i in range(len(self.spec.links)):
            origin = self.joint_translation(i)
            rotation = self.joint_rotation(i)
            if self.parent[i] < 0:
                R_WP, p_WP = self.base_pose
            else:
                R_WP, p_WP = poses[self.parent[i]]
            poses.append((R_WP @ rotation, p_WP + R_WP @ origin))
        return poses

    def point_in_world(self, link_name: str, anchor: str, offset) -> ca.SX:
        p_LA = self.local_point(link_name, anchor, offset)
        if link_name == self.spec.base.name:
            R_WL, p_WL = self.base_pose
        else:
            R_WL, p_WL = self._link_poses[self.link_names.index(link_name)]
        return p_WL + R_WL @ p_LA

    def _attachment_in_world(self, point: PointSpec) -> ca.SX:
        return self.point_in_world(point.link, point.anchor, point.offset)

    @cached_property
    def link_mass_properties(self) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
        """(mass, first moment h = m c, inertia about the link origin) per link, payloads included."""
        props = []
        for link in self.spec.links:
            bodies = [self._link_body(link)]
            for payload in self.spec.payloads:
                if payload.link == link.name:
                    com = self.local_point(link.name, payload.anchor, payload.offset)
                    bodies.append((ca.SX(payload.mass), com, ca.SX.zeros(3, 3)))
            props.append(inertia_about_origin(bodies))
        return props

    def _link_body(self, link) -> tuple[ca.SX, ca.SX, ca.SX]:
        """(mass, com, inertia about the com) of a link's own body: a box from its density, or
        the explicit values, kept or stretched along x with the length (see LinkSpec)."""
        length = self.link_length(link.name)
        if link.density is not None:
            mass = link.density * length * link.width * link.height
            return mass, ca.vertcat(length / 2, 0, 0), box_inertia_about_com(mass, length, link.width, link.height)
        inertia = inertia_matrix(link.inertia)
        if link.inertia_scaling == "kept":
            return ca.SX(link.mass), ca.SX(ca.DM(link.com)), ca.SX(ca.DM(inertia))
        # Stretch the matter along x by s about the joint: x -> s x with the mass per length kept.
        # The second moments S = sum m r r^T about the com (I = tr(S) 1 - S) become s D S D.
        s = length / link.inertia_length
        stretch = ca.diag(ca.vertcat(s, 1, 1))
        second = ca.DM(np.trace(inertia) / 2 * np.eye(3) - inertia)
        second = s * (stretch @ second @ stretch)
        return link.mass * s, stretch @ ca.DM(link.com), ca.trace(second) * ca.SX.eye(3) - second

    def _inverse_dynamics_expression(self) -> ca.SX:
        """Recursive Newton-Euler in link coordinates; gravity enters as a base acceleration.

        A floating base is the root body: its velocity and acceleration come from the six base
        coordinates, and its wrench maps back to them by virtual work (force in world for x, y,
        z; B^T times the moment for the Z-Y-X angles)."""
        n = len(self.spec.links)
        if self.floating:
            base_omega, base_alpha, base_acceleration, rate_map = self._base_motion
        else:
            base_omega, base_alpha, base_acceleration = ca.SX.zeros(3), ca.SX.zeros(3), ca.SX(-self.gravity)
        omega, domega, dv, R_PL, r_PL = [None] * n, [None] * n, [None] * n, [None] * n, [None] * n
        for i in range(n):
            R_PL[i] = self.joint_rotation(i)
            r_PL[i] = self.joint_translation(i)
            axis = ca.DM(self.joint_axis[i])
            qd, qdd = self._folded(self.qd, i), self._folded(self.qdd, i)
            if self.parent[i] < 0:
                w_P, dw_P, dv_P = base_omega, base_alpha, base_acceleration
            else:
                j = self.parent[i]
                w_P, dw_P, dv_P = omega[j], domega[j], dv[j]
            E = R_PL[i].T
            carried = E @ (dv_P + ca.cross(dw_P, r_PL[i]) + ca.cross(w_P, ca.cross(w_P, r_PL[i])))
            if self.prismatic[i]:  # the child slides along the axis: no turn, Coriolis 2 w x v and a along it
                omega[i] = E @ w_P
                domega[i] = E @ dw_P
                dv[i] = carried + 2 * ca.cross(omega[i], axis * qd) + axis * qdd
            else:
                omega[i] = E @ w_P + axis * qd
                domega[i] = E @ dw_P + axis * qdd + ca.cross(omega[i], axis * qd)
                dv[i] = carried

        def body_wrench(mass_properties, w, dw, a):
            mass, h, inertia = mass_properties
            force = mass * a + ca.cross(dw, h) + ca.cross(w, ca.cross(w, h))
            moment = inertia @ dw + ca.cross(w, inertia @ w) + ca.cross(h, a)
            return force, moment

        wrenches = [body_wrench(self.link_mass_properties[i], omega[i], domega[i], dv[i]) for i in range(n)]
        force, moment = [w[0] for w in wrenches], [w[1] for w in wrenches]
        base_force, base_moment = body_wrench(self.base_mass_properties, base_omega, base_alpha, base_acceleration) if self.floating else (ca.SX.zeros(3), ca.SX.zeros(3))
        tau = [ca.SX(0)] * (self.nq - self.n_base)  # per joint coordinate: a mimic's force folds into its master's
        for i in reversed(range(n)):
            own = ca.dot(ca.DM(self.joint_axis[i]), force[i] if self.prismatic[i] else moment[i])
            tau[self.link_coordinate[i] - self.n_base] += self.link_multiplier[i] * own  # virtual work: d q_i / d q_master
            f_P = R_PL[i] @ force[i]
            n_P = R_PL[i] @ moment[i] + ca.cross(r_PL[i], f_P)
            j = self.parent[i]
            if j >= 0:
                force[j], moment[j] = force[j] + f_P, moment[j] + n_P
            else:
                base_force, base_moment = base_force + f_P, base_moment + n_P
        if not self.floating:
            return ca.vertcat(*tau)
        R_WB, _ = self.base_pose
        return ca.vertcat(R_WB @ base_force, rate_map.T @ base_moment, *tau)

    # ---- numeric functions ----------------------------------------------------------

    @cached_property
    def inverse_dynamics(self) -> ca.Function:
        """tau = M(q,p) qdd + c(q,qd,p): joint torques needed for the motion (no actuators)."""
        expr = self._inverse_dynamics_expression()
        return ca.Function("inverse_dynamics", [self.q, self.qd, self.qdd, self.p], [expr], ["q", "qd", "qdd", "p"], ["tau"])

    @cached_property
    def end_effector_expression(self) -> ca.SX:
        points = [self.point_in_world(ee.link, ee.anchor, ee.offset) for ee in self.spec.end_effectors]
        return ca.vertcat(*points) if points else ca.SX(0, 1)

    @cached_property
    def movable_end_effector_rows(self) -> np.ndarray:
        """Rows of the stacked end-effector positions that the joints can move at all.

        A planar arm cannot move its hand out of its plane: those rows are constant, so they
        are checked once against the targets instead of being tracked (they would make the
        tracking Jacobian rank deficient)."""
        jacobian = ca.jacobian(self.end_effector_expression, self.q)
        rows = sorted(set(jacobian.sparsity().get_triplet()[0]))
        return np.array(rows, dtype=int)

    @cached_property
    def end_effector_positions(self) -> ca.Function:
        return ca.Function("end_effector_positions", [self.q, self.p], [self.end_effector_expression], ["q", "p"], ["p_WE"])

    @cached_property
    def actuator_length_expression(self) -> ca.SX:
        lengths = []
        for k in self.linear_actuator_indices:
            spec = self.spec.actuators[k]
            d = self._attachment_in_world(spec.attach_to) - self._attachment_in_world(spec.attach_from)
            lengths.append(ca.sqrt(ca.dot(d, d)))
        return ca.vertcat(*lengths) if lengths else ca.SX(0, 1)

    @cached_property
    def actuator_lengths(self) -> ca.Function:
        """Length of every linear actuator (in the order of linear_actuator_indices)."""
        return ca.Function("actuator_lengths", [self.q, self.p], [self.actuator_length_expression], ["q", "p"], ["l"])

    @cached_property
    def _fourbar_loops(self) -> list[dict]:
        """Per four-bar (order fourbar_indices): SX of its servo angle, cos(alpha), and loop points
        in the parent link's frame (servo S, rocker point P, crank tip C), with its bar lengths."""
        loops = []
        for k in self.fourbar_indices:
            spec = self.spec.actuators[k]
            j = self.joint_names.index(spec.joint)
            link = self.spec.links[j]
            servo = self.local_point(spec.servo.link, spec.servo.anchor, spec.servo.offset)
            origin = self.local_point(link.parent, link.joint.anchor, link.joint.offset)
            rotation = self.joint_rotation(j)
            rocker = origin + rotation @ self.local_point(link.name, spec.rocker.anchor, spec.rocker.offset)
            crank, coupler = self.scalar(spec.crank_length), self.scalar(spec.coupler_length)
            # The loop lies in the plane normal to the joint axis, seen from the parent link.
            axis = self.joint_axis_in_parent[j]
            angle, cosine = servo_angle(servo, rocker, crank, coupler, axis, spec.branch)
            tip = crank_tip(servo, angle, crank, axis)
            loops.append({"angle": angle, "cosine": cosine, "servo": servo, "rocker": rocker, "tip": tip, "crank": crank, "coupler": coupler, "joint": j, "origin": origin})
        return loops

    @cached_property
    def servo_angle_expression(self) -> ca.SX:
        return ca.vertcat(*[loop["angle"] for loop in self._fourbar_loops]) if self.fourbar_indices else ca.SX(0, 1)

    @cached_property
    def servo_angles(self) -> ca.Function:
        """Servo angle of every four-bar (order fourbar_indices), from the closed-form closure."""
        return ca.Function("servo_angles", [self.q, self.p], [self.servo_angle_expression], ["q", "p"], ["q_servo"])

    @cached_property
    def toggle_cosine_expression(self) -> ca.SX:
        return ca.vertcat(*[loop["cosine"] for loop in self._fourbar_loops]) if self.fourbar_indices else ca.SX(0, 1)

    @cached_property
    def loop_closure_residuals(self) -> ca.Function:
        """In-plane |C - P| - coupler length of every four-bar (paper eq. 10): zero when closed."""
        residuals = []
        for loop in self._fourbar_loops:
            u, v = plane_basis(self.joint_axis_in_parent[loop["joint"]])
            gap = loop["tip"] - loop["rocker"]
            residuals.append(ca.sqrt(ca.dot(ca.DM(u), gap) ** 2 + ca.dot(ca.DM(v), gap) ** 2) - loop["coupler"])
        expr = ca.vertcat(*residuals) if residuals else ca.SX(0, 1)
        return ca.Function("loop_closure_residuals", [self.q, self.p], [expr], ["q", "p"], ["residual"])

    @cached_property
    def fourbar_points(self) -> ca.Function:
        """World positions (3 x 4 per four-bar: servo, crank tip, rocker point, joint) for drawing."""
        columns = []
        for _k, loop in zip(self.fourbar_indices, self._fourbar_loops):
            link = self.spec.links[loop["joint"]]
            if link.parent == self.spec.base.name:
                R_WA, p_WA = self.base_pose
            else:
                R_WA, p_WA = self._link_poses[self.link_names.index(link.parent)]
            origin = self.local_point(link.parent, link.joint.anchor, link.joint.offset)
            columns += [p_WA + R_WA @ point for point in (loop["servo"], loop["tip"], loop["rocker"], origin)]
        expr = ca.horzcat(*columns) if columns else ca.SX(3, 0)
        return ca.Function("fourbar_points", [self.q, self.p], [expr], ["q", "p"], ["points"])

    # ---- moment arms that must not vanish (dead centres) ------------------------------

    def spanned_joints(self, actuator_index: int) -> list[int]:
        """Coordinates of q (joints) a linear actuator spans: those on the tree path between the
        links of its two attachment points, in link order. Its length depends on these only."""
        spec = self.spec.actuators[actuator_index]
        if not isinstance(spec, LinearActuatorSpec):
            raise ValueError(f"actuator '{spec.name}' is not linear")
        chains = [self._chain(point.link) for point in (spec.attach_from, spec.attach_to)]
        spanned = set(chains[0]) ^ set(chains[1])
        return sorted({self.link_coordinate[i] for i in spanned})

    def _chain(self, link_name: str) -> list[int]:
        """Link indices from a link up to the root (empty for the base)."""
        chain = []
        i = -1 if link_name == self.spec.base.name else self.link_names.index(link_name)
        while i >= 0:
            chain.append(i)
            i = self.parent[i]
        return chain

    @cached_property
    def linear_moment_arm_pairs(self) -> list[tuple[int, int]]:
        """(actuator index, coordinate of q) for every linear actuator and joint it spans."""
        return [(k, j) for k in self.linear_actuator_indices for j in self.spanned_joints(k)]

    @cached_property
    def actuator_length_jacobian(self) -> ca.SX:
        """dl/dq of every linear actuator (rows in linear_actuator_indices order), as
        d . (dd/dq) / sqrt(d . d + eps^2): equal to the exact derivative to O(eps^2 / l^2),
        and finite even where the two attachment points meet."""
        rows = []
        for k in self.linear_actuator_indices:
            spec = self.spec.actuators[k]
            d = self._attachment_in_world(spec.attach_to) - self._attachment_in_world(spec.attach_from)
            rows.append((d.T @ ca.jacobian(d, self.q)) / ca.sqrt(ca.dot(d, d) + LENGTH_EPSILON**2))
        return ca.vertcat(*rows) if rows else ca.SX(0, self.nq)

    @cached_property
    def linear_moment_arm_expression(self) -> ca.SX:
        """dl_k/dq_j (m) for every (k, j) of linear_moment_arm_pairs: the moment arm of actuator k
        about joint j, signed (it turns sign only through zero, at a dead centre)."""
        jacobian = self.actuator_length_jacobian
        rows = [jacobian[self.linear_actuator_indices.index(k), j] for k, j in self.linear_moment_arm_pairs]
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)

    @cached_property
    def fourbar_moment_arm_expression(self) -> ca.SX:
        """Two rows per four-bar (order fourbar_indices): the signed distances (m), in the loop's
        plane, from the servo axis S and from the joint axis O to the coupler line through the
        crank tip C and the rocker point P:

            servo side  ((C - S) x (P - C)) . n / coupler = crank sin(angle crank-coupler)
            joint side  ((P - O) x (C - P)) . n / coupler = |OP| sin(angle rocker-coupler)

        with n the joint axis. |P - C| is the coupler's length wherever the loop closes, so no
        norm is divided by. The servo side vanishes at the toggle (crank and coupler in line),
        the joint side where the rocker and coupler line up, where the servo cannot turn the joint."""
        rows = []
        for loop in self._fourbar_loops:
            basis = plane_basis(self.joint_axis_in_parent[loop["joint"]])
            servo, tip, rocker, origin, coupler = loop["servo"], loop["tip"], loop["rocker"], loop["origin"], loop["coupler"]
            rows += [_cross_in_plane(tip - servo, rocker - tip, basis) / coupler, _cross_in_plane(rocker - origin, tip - rocker, basis) / coupler]
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)

    @property
    def moment_arm_reference_pose(self) -> np.ndarray:
        """q (nq,) at which the sign of every moment arm is read: the first task's
        `initial_pose_deg` that is given (in task order), else the zero pose. A moment arm keeps
        the sign it has there (it could change only by passing zero, a dead centre)."""
        tasks = [self.spec.task] if self.spec.tasks is None else list(self.spec.tasks.values())
        poses = [getattr(task, "initial_pose_deg", None) for task in tasks]
        pose = next((p for p in poses if p is not None), None)
        joints = np.zeros(self.nq - self.n_base) if pose is None else joint_pose_coordinates(self.spec, pose)  # one per coordinate
        return np.concatenate([np.zeros(self.n_base), joints])

    @cached_property
    def moment_arm_expression(self) -> ca.SX:
        """R (nv x na): joint torques = R @ actuator forces. By virtual work each column is the
        derivative of the actuator's own coordinate: dl/dq for a linear actuator (a positive
        force extends it), dq_servo/dq = h for a four-bar (paper eqs. 6-7), a unit vector for a
        rotary servo on its joint."""
        columns = []
        dl_dq = ca.jacobian(self.actuator_length_expression, self.q) if self.linear_actuator_indices else None
        dservo_dq = ca.jacobian(self.servo_angle_expression, self.q) if self.fourbar_indices else None
        for k, act in enumerate(self.actuators):
            if act.kind in ("rotary", "prismatic"):  # a servo's torque or a joint motor's force is the joint's own
                column = ca.SX.zeros(self.nv)
                column[act.joint_index] = 1
            elif act.kind == "fourbar":
                column = dservo_dq[self.fourbar_indices.index(k), :].T
            else:
                column = dl_dq[self.linear_actuator_indices.index(k), :].T
            columns.append(column)
        return ca.horzcat(*columns)

    @cached_property
    def moment_arms(self) -> ca.Function:
        return ca.Function("moment_arms", [self.q, self.p], [self.moment_arm_expression], ["q", "p"], ["R"])

    @cached_property
    def mass_properties(self) -> ca.Function:
        """Per link: mass, first moment (3) and inertia about the link origin (9), as one row each."""
        rows = [ca.vertcat(m, h, ca.reshape(inertia, 9, 1)).T for m, h, inertia in self.link_mass_properties]
        return ca.Function("mass_properties", [self.p], [ca.vertcat(*rows)], ["p"], ["props"])

    @cached_property
    def joint_origins(self) -> ca.Function:
        """Position of every joint in its parent's frame (n x 3) at q = 0, a function of the design."""
        rows = [self.local_point(l.parent, l.joint.anchor, l.joint.offset).T for l in self.spec.links]
        return ca.Function("joint_origins", [self.p], [ca.vertcat(*rows)], ["p"], ["origins"])

    # ---- design values ----------------------------------------------------------------

    @property
    def design_values(self) -> np.ndarray:
        return np.array([p.value for p in self.parameters])

    @property
    def design_lower(self) -> np.ndarray:
        return np.array([p.lower for p in self.parameters])

    @property
    def design_upper(self) -> np.ndarray:
        return np.array([p.upper for p in self.parameters])

    def total_mass(self, design: np.ndarray) -> float:
        links = float(np.sum(self.mass_properties(design).full()[:, 0]))
        if self.floating:
            links += float(ca.Function("m", [self.p], [self.base_mass_properties[0]])(design))
        return links

    @cached_property
    def centre_of_mass(self) -> ca.Function:
        """World position of the robot's centre of mass, of (q, p): every link with its payloads, and a
        floating base's body with its payloads (a fixed base does not move, so it is left out)."""
        mass, first_moment = ca.SX(0), ca.SX.zeros(3)
        bodies = [(self.base_pose, self.base_mass_properties)] if self.floating else []
        bodies += list(zip(self._link_poses, self.link_mass_properties))
        for (R_WL, p_WL), (m, h, _) in bodies:
            mass += m
            first_moment += m * p_WL + R_WL @ h
        return ca.Function("centre_of_mass", [self.q, self.p], [first_moment / mass], ["q", "p"], ["p_WC"])


BASE_COORDINATES = ["base_x", "base_y", "base_z", "base_yaw", "base_pitch", "base_roll"]
LENGTH_EPSILON = 1e-9  # m: keeps d|d|/dq finite where two attachment points meet


def _cross_in_plane(a: ca.SX, b: ca.SX, basis: tuple[np.ndarray, np.ndarray]) -> ca.SX:
    """(a x b) . n of the in-plane parts of a and b, for the plane basis (u, v) with v = n x u."""
    u, v = ca.DM(basis[0]), ca.DM(basis[1])
    return ca.dot(u, a) * ca.dot(v, b) - ca.dot(v, a) * ca.dot(u, b)


def _rate(joint, field: str) -> float:
    """A joint's velocity or acceleration limit in SI (rad or m per s or s^2); np.inf for none."""
    if joint.prismatic:
        value = getattr(joint, field)
        return np.inf if value is None else float(value)
    value = getattr(joint, field + ("_deg_s" if field == "velocity_limit" else "_deg_s2"))
    return np.inf if value is None else float(np.deg2rad(value))


def _servo_ratings(spec) -> dict:
    return {
        "stall_torque": spec.stall_torque,
        "no_load_speed": None if spec.no_load_speed_deg_s is None else float(np.deg2rad(spec.no_load_speed_deg_s)),
        "torque_limit": spec.torque_limit,
    }


def _actuator(spec, coordinate_of: dict[str, int]) -> Actuator:
    if isinstance(spec, LinearActuatorSpec):
        return Actuator(
            spec.name, "linear", length_lower=spec.body_length, length_upper=spec.body_length + spec.stroke,
            max_speed=spec.max_speed, max_force=spec.max_force, min_moment_arm=spec.min_moment_arm,
        )
    if isinstance(spec, FourBarActuatorSpec):
        return Actuator(
            spec.name, "fourbar", joint_index=coordinate_of[spec.joint],
            servo_lower=float(np.deg2rad(spec.servo_lower_deg)), servo_upper=float(np.deg2rad(spec.servo_upper_deg)),
            toggle_cosine=float(np.cos(np.deg2rad(spec.toggle_margin_deg))),
            min_moment_arm=spec.min_moment_arm, **_servo_ratings(spec),
        )
    if isinstance(spec, PrismaticActuatorSpec):
        return Actuator(spec.name, "prismatic", joint_index=coordinate_of[spec.joint], max_speed=spec.max_speed, max_force=spec.max_force)
    return Actuator(spec.name, "rotary", joint_index=coordinate_of[spec.joint], **_servo_ratings(spec))


def _collect_parameters(spec: Spec) -> list[DesignParameter]:
    """Design parameters in spec order, each with the kind of place it is used (for reports)."""
    used: dict[str, str] = {}

    def mark(value, kind: str) -> None:
        if isinstance(value, str):
            reference = parameter_reference(value, spec.parameters)
            used.setdefault(value if reference is None else reference[1], kind)

    for link in spec.links:
        mark(link.length, "length")
        for v in link.joint.offset:
            mark(v, "other")
    for act in spec.actuators:
        if isinstance(act, LinearActuatorSpec):
            for v in (*act.attach_from.offset, *act.attach_to.offset):
                mark(v, "attachment")
        if isinstance(act, FourBarActuatorSpec):
            mark(act.crank_length, "length")
            mark(act.coupler_length, "length")
            for v in (*act.servo.offset, *act.rocker.offset):
                mark(v, "attachment")
    for item in (*spec.payloads, *spec.end_effectors):
        for v in item.offset:
            mark(v, "other")
    for name in spec.parameters:
        if name not in used:
            raise SpecError(f"parameters.{name}", "is declared but not used anywhere", "use it in a field of the robot or remove it")
    return [DesignParameter(n, p.value, p.lower, p.upper, used[n]) for n, p in spec.parameters.items()]


def build_robot(spec: Spec) -> Robot:
    return Robot(spec)
