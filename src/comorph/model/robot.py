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
from comorph.model.spatial import box_inertia_about_com, inertia_about_origin, rotation_about_axis
from comorph.spec import FourBarActuatorSpec, LinearActuatorSpec, PointSpec, Spec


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
    kind: str  # "rotary", "linear" or "fourbar"
    joint_index: int | None = None  # rotary and fourbar: the joint it drives
    length_lower: float | None = None  # linear: body length
    length_upper: float | None = None  # linear: body length + stroke
    servo_lower: float | None = None  # fourbar: servo angle range (rad)
    servo_upper: float | None = None
    toggle_cosine: float | None = None  # fourbar: |cos(alpha)| must stay below this


class Robot:
    """A fixed-base kinematic tree of box links driven by rotary and linear actuators.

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
        self.nq = len(spec.links)
        self.nv = self.nq
        self.np = len(self.parameters)
        self.gravity = np.array(spec.gravity, dtype=float)
        self.parent = [-1 if l.parent == spec.base.name else self.link_names.index(l.parent) for l in spec.links]
        self.joint_axis = [np.array(l.joint.axis) / np.linalg.norm(l.joint.axis) for l in spec.links]
        self.joint_lower = np.deg2rad([l.joint.lower_deg for l in spec.links])
        self.joint_upper = np.deg2rad([l.joint.upper_deg for l in spec.links])
        self.end_effector_names = [ee.name for ee in spec.end_effectors]
        self.actuators = [_actuator(a, self.joint_names) for a in spec.actuators]
        self.actuator_names = [a.name for a in self.actuators]
        self.na = len(self.actuators)
        self.linear_actuator_indices = [k for k, a in enumerate(self.actuators) if a.kind == "linear"]
        self.fourbar_indices = [k for k, a in enumerate(self.actuators) if a.kind == "fourbar"]

        self.q = ca.SX.sym("q", self.nq)
        self.qd = ca.SX.sym("qd", self.nv)
        self.qdd = ca.SX.sym("qdd", self.nv)
        self.p = ca.SX.sym("p", self.np)

    # ---- symbolic building blocks -------------------------------------------------

    def scalar(self, value) -> ca.SX:
        """A spec scalar as SX: a number, or the design parameter it names."""
        if isinstance(value, str):
            return self.p[self.parameter_names.index(value)]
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

    @cached_property
    def _link_poses(self) -> list[tuple[ca.SX, ca.SX]]:
        """(R_WL, p_WL) of every link frame, as SX in q and p."""
        poses = []
        for i, link in enumerate(self.spec.links):
            origin = self.local_point(link.parent, link.joint.anchor, link.joint.offset)
            rotation = rotation_about_axis(self.joint_axis[i], self.q[i])
            if self.parent[i] < 0:
                R_WP, p_WP = ca.SX.eye(3), ca.SX.zeros(3)
            else:
                R_WP, p_WP = poses[self.parent[i]]
            poses.append((R_WP @ rotation, p_WP + R_WP @ origin))
        return poses

    def point_in_world(self, link_name: str, anchor: str, offset) -> ca.SX:
        p_LA = self.local_point(link_name, anchor, offset)
        if link_name == self.spec.base.name:
            return p_LA
        R_WL, p_WL = self._link_poses[self.link_names.index(link_name)]
        return p_WL + R_WL @ p_LA

    def _attachment_in_world(self, point: PointSpec) -> ca.SX:
        return self.point_in_world(point.link, point.anchor, point.offset)

    @cached_property
    def link_mass_properties(self) -> list[tuple[ca.SX, ca.SX, ca.SX]]:
        """(mass, first moment h = m c, inertia about the link origin) per link, payloads included."""
        props = []
        for link in self.spec.links:
            length = self.link_length(link.name)
            mass = link.density * length * link.width * link.height
            bodies = [(mass, ca.vertcat(length / 2, 0, 0), box_inertia_about_com(mass, length, link.width, link.height))]
            for payload in self.spec.payloads:
                if payload.link == link.name:
                    com = self.local_point(link.name, payload.anchor, payload.offset)
                    bodies.append((ca.SX(payload.mass), com, ca.SX.zeros(3, 3)))
            props.append(inertia_about_origin(bodies))
        return props

    def _inverse_dynamics_expression(self) -> ca.SX:
        """Recursive Newton-Euler in link coordinates; gravity enters as a base acceleration."""
        n = self.nq
        omega, domega, dv, R_PL, r_PL = [None] * n, [None] * n, [None] * n, [None] * n, [None] * n
        for i, link in enumerate(self.spec.links):
            R_PL[i] = rotation_about_axis(self.joint_axis[i], self.q[i])
            r_PL[i] = self.local_point(link.parent, link.joint.anchor, link.joint.offset)
            axis = ca.DM(self.joint_axis[i])
            if self.parent[i] < 0:
                w_P, dw_P, dv_P = ca.SX.zeros(3), ca.SX.zeros(3), ca.SX(-self.gravity)
            else:
                j = self.parent[i]
                w_P, dw_P, dv_P = omega[j], domega[j], dv[j]
            E = R_PL[i].T
            omega[i] = E @ w_P + axis * self.qd[i]
            domega[i] = E @ dw_P + axis * self.qdd[i] + ca.cross(omega[i], axis * self.qd[i])
            dv[i] = E @ (dv_P + ca.cross(dw_P, r_PL[i]) + ca.cross(w_P, ca.cross(w_P, r_PL[i])))
        force = [None] * n
        moment = [None] * n
        for i in range(n):
            mass, h, inertia = self.link_mass_properties[i]
            w, dw = omega[i], domega[i]
            force[i] = mass * dv[i] + ca.cross(dw, h) + ca.cross(w, ca.cross(w, h))
            moment[i] = inertia @ dw + ca.cross(w, inertia @ w) + ca.cross(h, dv[i])
        tau = [None] * n
        for i in reversed(range(n)):
            tau[i] = ca.dot(ca.DM(self.joint_axis[i]), moment[i])
            j = self.parent[i]
            if j >= 0:
                f_P = R_PL[i] @ force[i]
                force[j] = force[j] + f_P
                moment[j] = moment[j] + R_PL[i] @ moment[i] + ca.cross(r_PL[i], f_P)
        return ca.vertcat(*tau)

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
            rotation = rotation_about_axis(self.joint_axis[j], self.q[j])
            rocker = origin + rotation @ self.local_point(link.name, spec.rocker.anchor, spec.rocker.offset)
            crank, coupler = self.scalar(spec.crank_length), self.scalar(spec.coupler_length)
            angle, cosine = servo_angle(servo, rocker, crank, coupler, self.joint_axis[j], spec.branch)
            tip = crank_tip(servo, angle, crank, self.joint_axis[j])
            loops.append({"angle": angle, "cosine": cosine, "servo": servo, "rocker": rocker, "tip": tip, "crank": crank, "coupler": coupler, "joint": j})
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
            u, v = plane_basis(self.joint_axis[loop["joint"]])
            gap = loop["tip"] - loop["rocker"]
            residuals.append(ca.sqrt(ca.dot(ca.DM(u), gap) ** 2 + ca.dot(ca.DM(v), gap) ** 2) - loop["coupler"])
        expr = ca.vertcat(*residuals) if residuals else ca.SX(0, 1)
        return ca.Function("loop_closure_residuals", [self.q, self.p], [expr], ["q", "p"], ["residual"])

    @cached_property
    def fourbar_points(self) -> ca.Function:
        """World positions (3 x 4 per four-bar: servo, crank tip, rocker point, joint) for drawing."""
        columns = []
        for k, loop in zip(self.fourbar_indices, self._fourbar_loops):
            link = self.spec.links[loop["joint"]]
            if link.parent == self.spec.base.name:
                R_WA, p_WA = ca.SX.eye(3), ca.SX.zeros(3)
            else:
                R_WA, p_WA = self._link_poses[self.link_names.index(link.parent)]
            origin = self.local_point(link.parent, link.joint.anchor, link.joint.offset)
            columns += [p_WA + R_WA @ point for point in (loop["servo"], loop["tip"], loop["rocker"], origin)]
        expr = ca.horzcat(*columns) if columns else ca.SX(3, 0)
        return ca.Function("fourbar_points", [self.q, self.p], [expr], ["q", "p"], ["points"])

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
            if act.kind == "rotary":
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
        """Position of every joint in its parent's frame (n x 3), a function of the design."""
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
        return float(np.sum(self.mass_properties(design).full()[:, 0]))


def _actuator(spec, joint_names: list[str]) -> Actuator:
    if isinstance(spec, LinearActuatorSpec):
        return Actuator(spec.name, "linear", length_lower=spec.body_length, length_upper=spec.body_length + spec.stroke)
    if isinstance(spec, FourBarActuatorSpec):
        return Actuator(
            spec.name, "fourbar", joint_index=joint_names.index(spec.joint),
            servo_lower=float(np.deg2rad(spec.servo_lower_deg)), servo_upper=float(np.deg2rad(spec.servo_upper_deg)),
            toggle_cosine=float(np.cos(np.deg2rad(spec.toggle_margin_deg))),
        )
    return Actuator(spec.name, "rotary", joint_index=joint_names.index(spec.joint))


def _collect_parameters(spec: Spec) -> list[DesignParameter]:
    """Design parameters in spec order, each with the kind of place it is used (for reports)."""
    used: dict[str, str] = {}

    def mark(value, kind: str) -> None:
        if isinstance(value, str):
            used.setdefault(value, kind)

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
