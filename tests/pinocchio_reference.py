"""An independent Pinocchio twin of a comorph robot, built from the spec alone.

Nothing here reads comorph's model: masses, centres of mass and inertias are computed from the
spec's own numbers (a link is a box from its joint along its local x, of density x length x width x
height, its inertia Pinocchio's `Inertia.FromBox`; or its explicit mass, com and inertia, kept or
stretched along x with its length; payloads are point masses; a floating base is a box centred on
its frame, or its explicit inertia), joints are placed at `anchor + offset` on their parent with
the URDF rotation `rpy_deg` (Pinocchio's own rpy), and design parameters are looked up by name.
Actuation is derived from the attachment points placed by Pinocchio's kinematics: linear
actuators by finite differences of their lengths, four-bars by finite differences of the servo
angle solved from the loop in the test, rotary servos on their joint.

The motion is checked in the problem's own transcription (`node_motion`): with `frames` (the
paper's), q at the frames and qd, qdd their finite differences; with `hermite`, q, qd, qdd of the
problem's quintic curve (`problem.motion_curve`) at every node (frames and collocation points). The
curve's derivatives are comorph's; the dynamics, kinematics, moment arms and limits are the twin's.

`floating_state` converts comorph's floating-base state (x, y, z, yaw, pitch, roll, joints) to
Pinocchio's free flyer.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from comorph.plan.motion_plan import finite_difference_operators
from comorph.spec import FourBarActuatorSpec, LinearActuatorSpec, PrismaticActuatorSpec, RotaryActuatorSpec

STEP = 1e-6  # central differences in q


def is_hermite(problem) -> bool:
    """True when the problem's motion is the Hermite curve (v and a are knot variables of x)."""
    return bool(problem.layout.derivative_knots)


def node_motion(problem, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd) at every node of the problem's transcription, each (nodes, nq): the frames with
    qd, qdd finite differences of q (frames), or the problem's quintic curve at `problem.node_times`
    (hermite: the frames and the collocation points between them)."""
    layout, plan = problem.layout, problem.plan
    if is_hermite(problem):
        q, qd, qdd = problem.motion_curve(x).evaluate(np.asarray(problem.node_times, dtype=float))
        return q, qd, qdd
    q = layout.q(x)
    D1, D2 = finite_difference_operators(plan.frames, plan.dt, plan.cyclic)
    return q, D1 @ q, D2 @ q


def between_node_times(problem, per_spacing: int = 3) -> np.ndarray:
    """((nodes - 1) * (per_spacing - 1),) the times that split every node spacing into `per_spacing`
    equal parts, in order: where the optimiser also bounds the actuator forces on the Hermite curve
    (its check points, three to a node spacing); none for the frame transcription."""
    if not is_hermite(problem):
        return np.zeros(0)
    t = np.asarray(problem.node_times, dtype=float)
    return (t[:-1, None] + np.diff(t)[:, None] * (np.arange(1, per_spacing) / per_spacing)[None, :]).ravel()


def frame_nodes(problem) -> np.ndarray:
    """(frames,) the node of every frame: frame k is node k (m + 1) with m collocation points per
    interval (m = 0 for the frame transcription). Checked against the problem's node times."""
    plan = problem.plan
    m = plan.collocation if is_hermite(problem) else 0
    nodes = np.arange(plan.frames) * (m + 1)
    times = np.asarray(problem.node_times, dtype=float)
    assert len(times) == (plan.frames - 1) * (m + 1) + 1 == problem.layout.nodes, (len(times), plan.frames, m)
    assert np.allclose(times[nodes], plan.times, rtol=0, atol=1e-12), (times[nodes], plan.times)
    return nodes


def parameter_values(spec, design=None) -> dict[str, float]:
    """Design parameter name -> value: the spec's values, or `design` (a dict, or a vector in the
    order the spec declares its parameters)."""
    names = list(spec.parameters)
    if design is None:
        return {name: float(p.value) for name, p in spec.parameters.items()}
    if isinstance(design, dict):
        return {name: float(design[name]) for name in names}
    design = np.asarray(design, dtype=float)
    assert design.shape == (len(names),), (design.shape, names)
    return dict(zip(names, design.tolist()))


def stretched_inertia(mass, com, entries, s) -> pin.Inertia:
    """Explicit inertia stretched along x by s (the mass per length kept): masses times s, x times s.
    About the com: sum m x^2 -> s^3, sum m y^2 and sum m z^2 -> s, xy and xz products -> s^2, yz -> s."""
    ixx, iyy, izz, ixy, ixz, iyz = entries
    sxx, syy, szz = (iyy + izz - ixx) / 2, (ixx + izz - iyy) / 2, (ixx + iyy - izz) / 2  # second moments
    sxx, syy, szz = s**3 * sxx, s * syy, s * szz
    tensor = np.array([
        [syy + szz, s**2 * ixy, s**2 * ixz],
        [s**2 * ixy, sxx + szz, s * iyz],
        [s**2 * ixz, s * iyz, sxx + syy],
    ])
    return pin.Inertia(mass * s, np.array(com, dtype=float) * [s, 1.0, 1.0], tensor)


def explicit_tensor(entries) -> np.ndarray:
    ixx, iyy, izz, ixy, ixz, iyz = entries
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


class SpecReference:
    """The robot of a spec at one design, in Pinocchio, with kinematics-based actuation and contacts.

    q, qd, qdd and generalized forces are in comorph's coordinates (base x, y, z, yaw, pitch, roll
    first for a floating base, then the joints in spec order)."""

    def __init__(self, spec, design=None):
        self.spec = spec
        self.values = parameter_values(spec, design)
        self.floating = spec.base.type == "floating"
        self.n_base = 6 if self.floating else 0
        self.lengths = {link.name: self.value(link.length) for link in spec.links}
        self.lengths[spec.base.name] = 0.0  # joints and points on the base sit at offsets from its origin
        self.model = self._build()
        self.data = self.model.createData()
        self.nq = self.n_base + len(spec.links)

    # ---- the model ------------------------------------------------------------------------

    def value(self, scalar) -> float:
        """A number, or a parameter by name, also written `-name`, `name + c` or `-name - c`."""
        if not isinstance(scalar, str):
            return float(scalar)
        if scalar in self.values:
            return self.values[scalar]
        text, constant = scalar, 0.0
        for operator in (" + ", " - "):
            if operator in text:
                text, number = text.rsplit(operator, 1)
                constant = float(number) if operator == " + " else -float(number)
                break
        text = text.strip()
        return (-self.values[text[1:].strip()] if text.startswith("-") else self.values[text]) + constant

    def local_point(self, link: str, anchor: str, offset) -> np.ndarray:
        point = np.array([self.value(v) for v in offset], dtype=float)
        if anchor == "end":
            point[0] += self.lengths[link]
        return point

    def _payloads(self, link: str) -> pin.Inertia:
        total = pin.Inertia.Zero()
        for payload in self.spec.payloads:
            if payload.link == link:
                total += pin.Inertia(payload.mass, self.local_point(link, payload.anchor, payload.offset), np.zeros((3, 3)))
        return total

    def link_inertia(self, link) -> pin.Inertia:
        """A link's own body (without payloads) about its frame."""
        length = self.lengths[link.name]
        if link.density is not None:
            mass = link.density * length * link.width * link.height
            box = pin.Inertia.FromBox(mass, length, link.width, link.height)  # centred on its own frame
            return pin.SE3(np.eye(3), np.array([length / 2, 0.0, 0.0])).act(box)
        if link.inertia_scaling == "kept":
            return pin.Inertia(link.mass, np.array(link.com, dtype=float), explicit_tensor(link.inertia))
        given_at = link.inertia_length if link.inertia_length is not None else self.spec.parameters[link.length].value
        return stretched_inertia(link.mass, link.com, link.inertia, length / given_at)

    def base_inertia(self) -> pin.Inertia:
        base = self.spec.base
        if base.inertia is None:
            body = pin.Inertia.FromBox(base.mass, base.length, base.width, base.height)
        else:
            body = pin.Inertia(base.mass, np.array(base.com, dtype=float), explicit_tensor(base.inertia))
        return body + self._payloads(base.name)

    def _build(self) -> pin.Model:
        spec = self.spec
        model = pin.Model()
        model.gravity.linear = np.array(spec.gravity, dtype=float)
        self.joint_ids = {spec.base.name: 0}
        if self.floating:
            root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "floating_base")
            model.appendBodyToJoint(root, self.base_inertia(), pin.SE3.Identity())
            model.addBodyFrame(spec.base.name, root, pin.SE3.Identity(), 0)
            self.joint_ids[spec.base.name] = root
        else:
            model.addFrame(pin.Frame(spec.base.name, 0, 0, pin.SE3.Identity(), pin.FrameType.BODY))
        for link in spec.links:
            joint = link.joint
            roll, pitch, yaw = np.deg2rad(joint.rpy_deg)
            placement = pin.SE3(pin.rpy.rpyToMatrix(roll, pitch, yaw), self.local_point(link.parent, joint.anchor, joint.offset))
            axis = np.array(joint.axis, dtype=float) / np.linalg.norm(joint.axis)
            kind = pin.JointModelPrismaticUnaligned(axis) if joint.type == "prismatic" else pin.JointModelRevoluteUnaligned(axis)
            joint_id = model.addJoint(self.joint_ids[link.parent], kind, placement, joint.name)
            model.appendBodyToJoint(joint_id, self.link_inertia(link) + self._payloads(link.name), pin.SE3.Identity())
            model.addBodyFrame(link.name, joint_id, pin.SE3.Identity(), 0)
            self.joint_ids[link.name] = joint_id
        return model

    @property
    def total_mass(self) -> float:
        return float(sum(inertia.mass for inertia in self.model.inertias))

    # ---- state ------------------------------------------------------------------------------

    def configuration(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return floating_state(q, np.zeros_like(q), np.zeros_like(q))[0] if self.floating else q

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """M(q) qdd + c(q, qd) (gravity included) in comorph's coordinates."""
        if not self.floating:
            return pin.rnea(self.model, self.data, np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float)).copy()
        q_pin, v_pin, a_pin, to_comorph = floating_state(q, qd, qdd)
        return to_comorph(pin.rnea(self.model, self.data, q_pin, v_pin, a_pin))

    def placements(self, q) -> dict[str, pin.SE3]:
        """World placement of every link frame (and of the base) at comorph's q."""
        pin.forwardKinematics(self.model, self.data, self.configuration(q))
        return {name: self.data.oMi[joint_id].copy() for name, joint_id in self.joint_ids.items()}

    def world_points(self, q, points) -> np.ndarray:
        """World positions of spec points (anything with link, anchor, offset) at comorph's q."""
        placements = self.placements(q)
        return np.array([placements[p.link].act(self.local_point(p.link, p.anchor, p.offset)) for p in points]).reshape(-1, 3)

    # ---- actuators ----------------------------------------------------------------------------

    @property
    def linear(self) -> list[LinearActuatorSpec]:
        return [a for a in self.spec.actuators if isinstance(a, LinearActuatorSpec)]

    @property
    def fourbars(self) -> list[FourBarActuatorSpec]:
        return [a for a in self.spec.actuators if isinstance(a, FourBarActuatorSpec)]

    def actuator_lengths(self, q) -> np.ndarray:
        """Length of every linear actuator (spec order), between its attachment points."""
        ends = [end for a in self.linear for end in (a.attach_from, a.attach_to)]
        if not ends:
            return np.zeros(0)
        points = self.world_points(q, ends)
        return np.linalg.norm(points[1::2] - points[0::2], axis=1)

    def fourbar_loops(self, q) -> list[dict]:
        """Per four-bar (spec order): the servo angle solved from the loop's points, measured about
        the joint axis from the parent link's x axis (y when x is the axis), and cos(alpha), the
        crank-coupler angle's cosine (the toggle is at +-1)."""
        placements = self.placements(q)
        links = {link.joint.name: link for link in self.spec.links}
        loops = []
        for act in self.fourbars:
            link = links[act.joint]
            parent = placements[link.parent]
            roll, pitch, yaw = np.deg2rad(link.joint.rpy_deg)
            axis_parent = pin.rpy.rpyToMatrix(roll, pitch, yaw) @ (np.array(link.joint.axis, dtype=float) / np.linalg.norm(link.joint.axis))
            seed = np.array([1.0, 0.0, 0.0]) if abs(axis_parent[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            u_parent = seed - (seed @ axis_parent) * axis_parent
            axis, u = parent.rotation @ axis_parent, parent.rotation @ (u_parent / np.linalg.norm(u_parent))
            v = np.cross(axis, u)
            servo = parent.act(self.local_point(act.servo.link, act.servo.anchor, act.servo.offset))
            rocker = placements[link.name].act(self.local_point(act.rocker.link, act.rocker.anchor, act.rocker.offset))
            d = rocker - servo
            distance = np.hypot(d @ u, d @ v)
            crank, coupler = self.value(act.crank_length), self.value(act.coupler_length)
            cosine = (crank**2 + distance**2 - coupler**2) / (2 * crank * distance)
            angle = np.arctan2(d @ v, d @ u) + act.branch * np.arccos(np.clip(cosine, -1.0, 1.0))
            loops.append({"angle": angle, "cosine": cosine})
        return loops

    def servo_angles(self, q) -> np.ndarray:
        return np.array([loop["angle"] for loop in self.fourbar_loops(q)])

    def derivative(self, function, q, step=STEP) -> np.ndarray:
        """d function / d q in comorph's coordinates, by central differences: (outputs, nq)."""
        q = np.asarray(q, dtype=float)
        columns = []
        for j in range(self.nq):
            dq = np.zeros(self.nq)
            dq[j] = step
            columns.append((np.ravel(function(q + dq)) - np.ravel(function(q - dq))) / (2 * step))
        return np.array(columns).T

    def actuation(self, q) -> np.ndarray:
        """(nv, na) joint torques per unit actuator force, by virtual work: a rotary servo acts on its
        joint, a linear actuator through dl/dq, a four-bar through d(servo angle)/dq."""
        joints = [link.joint.name for link in self.spec.links]
        dl = self.derivative(self.actuator_lengths, q) if self.linear else None
        dservo = self.derivative(self.servo_angles, q) if self.fourbars else None
        columns = []
        for act in self.spec.actuators:
            if isinstance(act, (RotaryActuatorSpec, PrismaticActuatorSpec)):
                columns.append(np.eye(self.nq)[self.n_base + joints.index(act.joint)])
            elif isinstance(act, LinearActuatorSpec):
                columns.append(dl[self.linear.index(act)])
            else:
                columns.append(dservo[self.fourbars.index(act)])
        return np.column_stack(columns)

    def contact_jacobian(self, q, feet: list[str]) -> np.ndarray:
        """(3 * feet, nv): d(foot positions)/dq of the named end effectors."""
        effectors = {ee.name: ee for ee in self.spec.end_effectors}
        points = [effectors[name] for name in feet]
        return self.derivative(lambda qq: self.world_points(qq, points), q)

    # ---- the equation of motion of a point x ------------------------------------------------------

    def equation_of_motion_residual(self, problem, x) -> np.ndarray:
        """(nodes, nv): M qdd + c - R tau - sum_j J_j^T f_j at every node of x (`node_motion`: the
        frames, and with the Hermite curve its collocation points too), everything but the motion
        from this reference."""
        layout, plan = problem.layout, problem.plan
        q, qd, qdd = node_motion(problem, x)
        tau, forces = layout.tau(x), layout.contact_forces(x)
        assert tau.shape[0] == q.shape[0] == layout.nodes, (tau.shape, q.shape, layout.nodes)
        residuals = []
        for i in range(len(q)):
            residual = self.inverse_dynamics(q[i], qd[i], qdd[i]) - self.actuation(q[i]) @ tau[i]
            if plan.contact_names:
                residual -= self.contact_jacobian(q[i], plan.contact_names).T @ forces[i].ravel()
            residuals.append(residual)
        return np.array(residuals)

    def required_forces(self, problem, x, times: np.ndarray | None = None) -> np.ndarray:
        """(nodes, na): the actuator forces x's motion needs, R^-1 (M qdd + c) at every node
        (`node_motion`), or at `times` on the motion curve, for a robot without contacts and with
        one actuator per joint (its forces follow from its motion)."""
        assert not problem.plan.contact_names and len(self.spec.actuators) == self.nq
        q, qd, qdd = node_motion(problem, x) if times is None else problem.motion_curve(x).evaluate(np.asarray(times, dtype=float))
        return np.array([np.linalg.solve(self.actuation(qi), self.inverse_dynamics(qi, vi, ai)) for qi, vi, ai in zip(q, qd, qdd)])

    def required_peak(self, problem, x) -> float:
        """The largest |force| of `required_forces` at the nodes and at `between_node_times`: the
        peak the optimiser lowers."""
        between = between_node_times(problem)
        return float(max(np.abs(self.required_forces(problem, x)).max(), np.abs(self.required_forces(problem, x, between)).max(initial=0.0) if len(between) else 0.0))

    def inequality_violations(self, problem, x) -> dict[str, float]:
        """Worst violation (0 if none) of each kind of inequality at x, from the spec's own limits:
        joint limits (and the base pitch limit), design bounds, linear strokes, four-bar servo ranges
        and toggle margins, friction pyramids, and with the Hermite curve the ratings
        (`rating_violations`); at every node (`node_motion`: the frames, and with the
        Hermite curve its collocation points too)."""
        spec, layout = self.spec, problem.layout
        q = node_motion(problem, x)[0]
        joints = q[:, self.n_base :]
        lower = np.array([link.joint.lower if link.joint.type == "prismatic" else np.deg2rad(link.joint.lower_deg) for link in spec.links])
        upper = np.array([link.joint.upper if link.joint.type == "prismatic" else np.deg2rad(link.joint.upper_deg) for link in spec.links])
        worst = {"joint limits": max(0.0, (lower - joints).max(), (joints - upper).max())}
        if self.floating:
            pitch = np.deg2rad(spec.base.pitch_limit_deg)
            worst["joint limits"] = max(worst["joint limits"], (np.abs(q[:, 4]) - pitch).max())
        design = layout.design(x)
        bounds = np.array([[p.lower, p.upper] for p in spec.parameters.values()]).reshape(-1, 2)
        worst["design bounds"] = max(0.0, (bounds[:, 0] - design).max(initial=0.0), (design - bounds[:, 1]).max(initial=0.0))
        strokes, servos, toggles = [0.0], [0.0], [0.0]
        for qi in q:
            for act, length in zip(self.linear, self.actuator_lengths(qi)):
                strokes.append(max(act.body_length - length, length - act.body_length - act.stroke))
            for act, loop in zip(self.fourbars, self.fourbar_loops(qi)):
                servos.append(max(np.deg2rad(act.servo_lower_deg) - loop["angle"], loop["angle"] - np.deg2rad(act.servo_upper_deg)))
                toggles.append(abs(loop["cosine"]) - np.cos(np.deg2rad(act.toggle_margin_deg)))
        worst["strokes"], worst["servo ranges"], worst["toggle margins"] = max(strokes), max(servos), max(toggles)
        if is_hermite(problem):  # the ratings: the problem bounds them at every node of the curve only
            worst.update(self.rating_violations(problem, x))
        mu = problem.plan.friction_coefficient
        forces = layout.contact_forces(x)[layout.stance] if layout.n_contacts else np.zeros((0, 3))
        worst["friction"] = max(0.0, (-forces[:, 2]).max(initial=0.0), (np.abs(forces[:, :2]) - mu * forces[:, 2:3]).max(initial=0.0))
        return worst


    def rating_violations(self, problem, x) -> dict[str, float]:
        """Worst violation (0 if none) of the spec's speed and force ratings at every node of x's
        curve: joint speed and acceleration limits; an actuator's speed (its coordinate's rate,
        the twin's moment arms times qd: a linear actuator's length rate, a servo's or a four-bar
        crank's angular speed) within max_speed or on its servo's torque-speed line
        |tau| <= stall (1 - |speed| / no_load), and |tau| within max_force or torque_limit."""
        spec = self.spec
        q, qd, qdd = node_motion(problem, x)
        tau = problem.layout.tau(x)
        def limit(joint, field):  # SI: a prismatic joint's own m/s and m/s^2, a revolute one's degrees in rad
            value = getattr(joint, field) if joint.type == "prismatic" else getattr(joint, field + ("_deg_s" if field == "velocity_limit" else "_deg_s2"))
            return np.inf if value is None else (value if joint.type == "prismatic" else np.deg2rad(value))
        speed_limit = np.array([limit(link.joint, "velocity_limit") for link in spec.links])
        acceleration_limit = np.array([limit(link.joint, "acceleration_limit") for link in spec.links])
        joints = slice(self.n_base, None)
        worst = {
            "joint speeds": max(0.0, (np.abs(qd[:, joints]) - speed_limit).max()),
            "joint accelerations": max(0.0, (np.abs(qdd[:, joints]) - acceleration_limit).max()),
        }
        speeds = np.array([self.actuation(qi).T @ vi for qi, vi in zip(q, qd)])  # (nodes, na)
        speed, torque_speed, force = [0.0], [0.0], [0.0]
        for k, act in enumerate(spec.actuators):
            if isinstance(act, (LinearActuatorSpec, PrismaticActuatorSpec)):
                cap, top_speed = act.max_force, act.max_speed
            else:
                cap, top_speed = act.torque_limit, None
                if act.stall_torque is not None:
                    no_load = np.deg2rad(act.no_load_speed_deg_s)
                    torque_speed.append((np.abs(tau[:, k]) - act.stall_torque * (1 - np.abs(speeds[:, k]) / no_load)).max())
            if top_speed is not None:
                speed.append((np.abs(speeds[:, k]) - top_speed).max())
            if cap is not None:
                force.append((np.abs(tau[:, k]) - cap).max())
        worst["actuator speeds"], worst["torque-speed lines"], worst["force ratings"] = max(speed), max(torque_speed), max(force)
        return worst


def pinocchio_model(robot_or_spec, design=None) -> pin.Model:
    """The spec's Pinocchio model at a design (a vector in spec parameter order, or a dict): only
    the spec is read, not comorph's model. A robot stands for its spec."""
    return SpecReference(getattr(robot_or_spec, "spec", robot_or_spec), design).model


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


def assert_physical(problem, x, spec=None, limit_tolerance=1e-9, force_tolerance=1e-8) -> SpecReference:
    """Assert that x is a valid point of its robot and plan, checked from the spec alone with the
    twin, not with the problem's residuals: no spec limit or friction pyramid crossed at any node,
    every end effector with a target on its (plan-scaled) target and a planned base on its plan at
    every frame, and the forces balancing the dynamics at every node. The nodes are the problem's
    transcription's (`node_motion`): the frames, or with the Hermite curve the frames and the
    collocation points between them. Returns the twin (at x's design)."""
    spec = spec if spec is not None else problem.robot.spec
    layout, plan = problem.layout, problem.plan
    reference = SpecReference(spec, layout.design(x))
    violations = reference.inequality_violations(problem, x)
    assert max(violations.values()) <= limit_tolerance, violations
    q = node_motion(problem, x)[0][frame_nodes(problem)]  # (frames, nq): the curve at the frames
    assert np.allclose(q, layout.q(x), rtol=0, atol=1e-9)  # a curve through its knots
    kappa = layout.kappa(x)
    effectors = {ee.name: ee for ee in spec.end_effectors}
    names = list(plan.targets)
    for i in range(plan.frames):
        reached = reference.world_points(q[i], [effectors[name] for name in names])
        target = np.array([kappa * plan.targets[name][i] for name in names]).reshape(-1, 3)
        assert np.allclose(reached, target, rtol=0, atol=1e-6), (i, reached, target)
    if reference.floating and not spec.base.optimize_trajectory:
        assert np.allclose(q[:, :3], kappa * plan.base_position, rtol=0, atol=1e-9)
        assert np.allclose(q[:, 3:6], plan.base_orientation, rtol=0, atol=1e-9)
    # The forces balance the dynamics at every node.
    scale = 1.0 + max(np.abs(layout.tau(x)).max(), np.abs(layout.contact_forces(x)).max(initial=0.0))
    residual = reference.equation_of_motion_residual(problem, x)
    assert len(residual) == layout.nodes
    assert np.abs(residual).max() <= force_tolerance * scale, np.abs(residual).max()
    return reference
