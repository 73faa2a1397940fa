"""Contacts between frames (Hermite transcription): a foot in stance stays where it stands at every
collocation point of its stance (exactly) and at every check point between them (within
STANCE_TOLERANCE), a foot in swing stays above the ground at every collocation point of its swing,
and it lands moving down and lifts off moving up (`foot_approach`). At the frames the plan's foot
targets already say where the feet are."""

from __future__ import annotations

import casadi as ca
import numpy as np

from comorph.model.robot import Robot
from comorph.plan.inverse_kinematics import target_vector
from comorph.plan.motion_plan import MotionPlan
from comorph.problem.inequalities import NodeFunctionBounds
from comorph.problem.layout import VariableLayout
from comorph.problem.residuals import contact_point_rows
from comorph.problem.sets import ConstraintSet, SelectedRows, frame_blocks
from comorph.problem.transcription import NodeStencil, Transcription, weighted_sum

# How far (m, each axis) a stance foot may move off its foothold at a check point between the
# collocation points: half the verification's 1 mm, so the curve between check points keeps
# room (a smooth excess falls with the square of the spacing).
STANCE_TOLERANCE = 0.5e-3

# How fast (m/s) a foot may still move up as it lands (or down as it lifts off): stance feet are
# held still to 1e-9 m, which leaves speeds of order 1e-6 m/s at those frames; landings at 18 mm/s
# came from 1-2 mm below the ground.
APPROACH_SPEED_TOLERANCE = 1e-3

# The approach funnel (SwingClearance) asks at most this share of a foot's highest swing target
# above its ground, so a long swing with a low lift keeps room for its curve.
APPROACH_FUNNEL_SHARE = 0.5


class _FootRows(ConstraintSet):
    """Rows that read one coordinate of one foot at one interior node: value and Jacobian through
    the node's position stencil (and the design)."""

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout, stencil: NodeStencil, rows: list[tuple[int, int, int]]):
        # rows: (node, foot, axis) triples; feet in plan.contact_names order.
        self.layout, self.stencil = layout, stencil
        self.row_node = np.array([r[0] for r in rows], dtype=int)
        self.row_coordinate = np.array([3 * r[1] + r[2] for r in rows], dtype=int)
        self.rows = len(rows)
        points = robot.end_effector_expression[contact_point_rows(robot, plan)] if plan.contact_names else ca.SX(0, 1)
        self.nodes = stencil.position_index.shape[0]
        q, p = robot.q, robot.p
        self._points = ca.Function("feet", [q, p], [points])
        self._diff = ca.Function("feet_diff", [q, p], [points, ca.densify(ca.jacobian(points, q)), ca.densify(ca.jacobian(points, p))]).map(self.nodes)
        index = stencil.position_index[self.row_node].reshape(self.rows, -1)  # (rows, width * nq)
        design = np.broadcast_to(layout.design_index, (self.rows, layout.n_design))
        row_ids = np.arange(self.rows)
        self._q_pattern = (np.repeat(row_ids, index.shape[1]), index.ravel())
        self._p_pattern = (np.repeat(row_ids, layout.n_design), design.ravel())

    def _symbolic_values(self, x: ca.SX) -> ca.SX:
        """The rows' foot coordinates as SX of a symbolic x (for the NLP)."""
        design = x[self.layout.design_index.tolist()]
        values = []
        for node, coordinate in zip(self.row_node, self.row_coordinate):
            q = weighted_sum(self.stencil.position_index[node], self.stencil.position_weights[node], x)
            values.append(self._points(q, design)[int(coordinate)])
        return ca.vertcat(*values) if values else ca.SX(0, 1)

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self.calc_diff(x)[0]

    def _positions(self, x: np.ndarray):
        """(values (rows,), d/d stencil (rows, width * nq), d/d design (rows, np))."""
        out = self._diff(self.stencil.positions(x).T, self.layout.design(x))
        values = out[0].full().T[self.row_node, self.row_coordinate]
        d_q = frame_blocks(out[1], self.nodes)[self.row_node, self.row_coordinate]  # (rows, nq)
        d_p = frame_blocks(out[2], self.nodes)[self.row_node, self.row_coordinate]
        weights = self.stencil.position_weights[self.row_node]  # (rows, width)
        return values, (weights[:, :, None] * d_q[:, None, :]).reshape(len(self.row_node), -1), d_p

    # Rows against a foothold (subclasses set self.targets and self.axes): the foot's coordinate
    # minus its kappa-scaled foothold, and its Jacobian entries in the order of _offset_pattern.

    def _offset_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        parts = [self._q_pattern, self._p_pattern]
        if self.layout.plan_scale:
            parts.append((np.arange(len(self.row_node)), self.layout.plan_scale_index[self.axes]))
        return np.concatenate([r for r, _ in parts]), np.concatenate([c for _, c in parts])

    def _offsets(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, d_q, d_p = self._positions(x)
        kappa = self.layout.kappa(x)[self.axes]
        entries = [d_q.ravel(), d_p.ravel()]
        if self.layout.plan_scale:
            entries.append(-self.targets)
        return values - kappa * self.targets, np.concatenate(entries)

    def _symbolic_offsets(self, x: ca.SX) -> ca.SX:
        kappa = x[self.layout.plan_scale_index.tolist()] if self.layout.plan_scale else ca.DM.ones(3)
        scale = ca.vertcat(*[kappa[int(a)] for a in self.axes])
        return self._symbolic_values(x) - scale * self.targets


def _footholds(robot: Robot, plan: MotionPlan, transcription: Transcription, row_node: np.ndarray, row_coordinate: np.ndarray) -> np.ndarray:
    """Each row's foothold coordinate (unscaled): the foot's target at the frame its stance
    interval starts from."""
    if not len(row_node):
        return np.zeros(0)
    targets = target_vector(robot, plan)[:, contact_point_rows(robot, plan)]  # (frames, 3 * feet)
    return targets[transcription.node_interval[row_node], row_coordinate]


class StanceContact(_FootRows):
    """A stance foot's position at every interior node of its stance equals its planned foothold
    (kappa-scaled like the plan's targets): no sliding or sinking between frames."""

    name = "stance_contact"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout, stencil: NodeStencil, transcription: Transcription):
        stance = layout.stance
        frame = transcription.frame_of_node
        rows = [(n, c, a) for n in np.flatnonzero(frame < 0) for c in np.flatnonzero(stance[n]) for a in range(3)]
        super().__init__(robot, plan, layout, stencil, rows)
        self.targets = _footholds(robot, plan, transcription, self.row_node, self.row_coordinate)
        self.axes = self.row_coordinate % 3
        self.pattern = self._offset_pattern()

    def expression(self, x: ca.SX) -> ca.SX:
        """The residual as SX of a symbolic x (for the NLP)."""
        return self._symbolic_offsets(x) if self.rows else ca.SX(0, 1)

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._offsets(x) if self.rows else (np.zeros(0), np.zeros(0))


class StanceBetweenPoints(_FootRows):
    """A stance foot within STANCE_TOLERANCE of its foothold, on each axis, at every check point
    of its stance that is not a collocation point (StanceContact holds it exactly there): two
    margins per coordinate, tolerance + (p - foothold) and tolerance - (p - foothold). Without
    them a foot held at the points drifts between them on slow, heavy intervals."""

    name = "stance_between_points"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout, stencil: NodeStencil, check: Transcription, node_times: np.ndarray, labels: list[str]):
        # stencil, check: the check points' (Transcription.refined); node_times: the collocation nodes'.
        stance = check.node_stance(plan.stance())  # inside intervals only: in stance at both ends
        at_node = np.isclose(check.node_times[:, None], node_times[None, :], rtol=0.0, atol=1e-9).any(axis=1)
        points = np.flatnonzero((check.frame_of_node < 0) & ~at_node)
        rows = [(n, c, a) for n in points for c in np.flatnonzero(stance[n]) for a in range(3)]
        super().__init__(robot, plan, layout, stencil, rows)
        self.targets = _footholds(robot, plan, check, self.row_node, self.row_coordinate)
        self.axes = self.row_coordinate % 3
        self.rows = 2 * len(rows)  # lower then upper margin of each coordinate
        names = plan.contact_names
        within = f"stance foot within {STANCE_TOLERANCE * 1e3:g} mm of its foothold"
        self.labels = [f"{names[c]} {'xyz'[a]} at {labels[n]} ({within}, {side})" for n, c, a in rows for side in ("from below", "from above")]
        rows_of, columns = self._offset_pattern()
        # Row 2i is coordinate i's lower margin, 2i + 1 its upper one.
        self.pattern = (np.concatenate([2 * rows_of, 2 * rows_of + 1]), np.concatenate([columns, columns]))

    def expression(self, x: ca.SX) -> ca.SX:
        """The margins as SX of a symbolic x (for the NLP)."""
        if not self.rows:
            return ca.SX(0, 1)
        offset = self._symbolic_offsets(x)
        return ca.reshape(ca.horzcat(STANCE_TOLERANCE + offset, STANCE_TOLERANCE - offset).T, -1, 1)

    def calc(self, x: np.ndarray) -> np.ndarray:
        return self.calc_diff(x)[0]

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.rows:
            return np.zeros(0), np.zeros(0)
        offset, entries = self._offsets(x)
        margins = np.column_stack([STANCE_TOLERANCE + offset, STANCE_TOLERANCE - offset]).ravel()
        return margins, np.concatenate([entries, -entries])


def approach_funnel(stance: np.ndarray, node_times: np.ndarray, cyclic: bool, jerk: float, cap: np.ndarray) -> np.ndarray:
    """(nodes, feet) m: how much higher than the swing clearance a foot must be at each node,
    jerk x t^3 / 6 with t its time to the nearest node where it stands (its nearest lift-off or
    touch-down; a cyclic plan wraps around), at most cap[foot] (0 for a foot that never stands).
    The curve is C2 and a stance foot stands still, so a foot leaves and meets the ground with no
    speed and no acceleration: its height grows as t^3 next to the contact change, and a funnel
    linear or quadratic in t asks more there than any smooth lift has once the points are close
    (a quadratic one, 0.2 m/s^2, made the servo walk's initial motion invalid at 20 points)."""
    period = node_times[-1] - node_times[0]
    funnel = np.zeros(stance.shape)
    for foot in range(stance.shape[1]):
        standing = node_times[stance[:, foot]]
        if not standing.size:
            continue
        gap = np.abs(node_times[:, None] - standing[None, :])
        if cyclic:
            gap = np.minimum(gap, period - gap)
        funnel[:, foot] = np.minimum(jerk * gap.min(axis=1) ** 3 / 6.0, cap[foot])
    return funnel


class SwingClearance(_FootRows):
    """A swing foot's height at every interior node of its swing is at least `clearance` above the
    ground under it (the lowest height the plan gives that foot in stance), plus a funnel that
    grows with the time to its nearest lift-off or touch-down (approach_funnel, at most
    APPROACH_FUNNEL_SHARE of the foot's highest swing target). Without the funnel the optimiser
    flattened the servo walk's last swing node to the 0.1 mm step margin 56 ms before a touch-down
    (0.71 mm in the initial motion): in MuJoCo the foot landed 37 ms early and its hip-roll servo
    took 0.75 N m against 0.20 planned."""

    name = "swing_clearance"

    def __init__(self, robot: Robot, plan: MotionPlan, layout: VariableLayout, stencil: NodeStencil, transcription: Transcription, clearance: float, node_labels: list[str], approach_jerk: float = 0.0):
        stance = layout.stance
        frame = transcription.frame_of_node
        up = int(np.argmax(np.abs(robot.gravity)))  # the vertical axis
        rows = [(n, c, up) for n in np.flatnonzero(frame < 0) for c in np.flatnonzero(~stance[n])]
        super().__init__(robot, plan, layout, stencil, rows)
        targets = target_vector(robot, plan)[:, contact_point_rows(robot, plan)]
        sign = 1.0 if robot.gravity[up] < 0 else -1.0  # heights measured against gravity
        heights = sign * targets[:, up::3]  # (frames, feet)
        plan_stance = plan.stance()
        any_stance = heights[plan_stance].min() if plan_stance.any() else 0.0
        # The ground under a foot: the lowest it stands in the plan (any foot's if it never stands).
        ground = [heights[plan_stance[:, c], c].min() if plan_stance[:, c].any() else any_stance for c in range(heights.shape[1])]
        self.sign = sign
        swing_peak = [(heights[~plan_stance[:, c], c] - ground[c]).max(initial=0.0) for c in range(heights.shape[1])]
        # Where the foot stands at each node, its touch-down and lift-off frames included.
        funnel = approach_funnel(transcription.node_stance(plan_stance), transcription.node_times, plan.cyclic, approach_jerk, APPROACH_FUNNEL_SHARE * np.array(swing_peak))
        self.floor = np.array([ground[c] + clearance + funnel[n, c] for n, c, _ in rows]) if rows else np.zeros(0)
        names = plan.contact_names
        self.labels = [f"{names[c]} height at {node_labels[n]} (swing clearance)" for n, c, _ in rows]
        self.pattern = (np.concatenate([self._q_pattern[0], self._p_pattern[0]]), np.concatenate([self._q_pattern[1], self._p_pattern[1]]))

    def expression(self, x: ca.SX) -> ca.SX:
        """The margins as SX of a symbolic x (for the NLP)."""
        return self.sign * self._symbolic_values(x) - self.floor if self.rows else ca.SX(0, 1)

    def calc_diff(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not self.rows:
            return np.zeros(0), np.zeros(0)
        values, d_q, d_p = self._positions(x)
        return self.sign * values - self.floor, self.sign * np.concatenate([d_q.ravel(), d_p.ravel()])


def has_contact_changes(plan: MotionPlan) -> bool:
    """True when some foot lifts off or touches down between two frames of the plan."""
    stance = plan.stance()
    return bool((stance[:-1] != stance[1:]).any())


def foot_approach(robot: Robot, plan: MotionPlan, layout: VariableLayout, stencil: NodeStencil, transcription: Transcription) -> SelectedRows:
    """A foot lands moving down or not at all, and lifts off moving up or not at all: its vertical
    speed at its touch-down frame <= 0 and at its lift-off frame >= 0, each within
    APPROACH_SPEED_TOLERANCE. A foot landing while it
    moves up came from below the ground: the linear walk's and the rolling Tetrabot's swing feet
    dipped 1-2 mm into it just before touch-down (the swing clearance holds at the collocation
    points only) and MuJoCo's stiff contact replayed the landing as a force spike."""
    stance = plan.stance()
    up = int(np.argmax(np.abs(robot.gravity)))
    sign = 1.0 if robot.gravity[up] < 0 else -1.0  # speeds measured against gravity
    landing, lifting = ~stance[:-1] & stance[1:], stance[:-1] & ~stance[1:]  # (intervals, feet)
    changes = sorted({(k + 1, c, "touch-down") for k, c in zip(*np.nonzero(landing))} | {(k, c, "lift-off") for k, c in zip(*np.nonzero(lifting))})
    frames = sorted({frame for frame, _, _ in changes})
    nodes = transcription.node_of_frame[frames] if frames else np.zeros(0, int)
    at = NodeStencil(*(getattr(stencil, f)[nodes] for f in ("index", "position", "velocity", "acceleration", "position_index", "position_weights")))
    points = robot.end_effector_expression[contact_point_rows(robot, plan)]
    speeds = sign * (ca.jacobian(points, robot.q) @ robot.qd)[up::3]  # each foot's upward speed
    tau = ca.SX.sym("tau", robot.na)
    names = [f"{foot} vertical" for foot in plan.contact_names]
    tolerance = APPROACH_SPEED_TOLERANCE
    inner = NodeFunctionBounds("foot_approach", robot, layout, at, [f"frame {f}" for f in frames], speeds, tau, -tolerance, tolerance, names, "speed", reads_forces=False)
    # Rows of the inner set per node: every foot's lower bound (speed >= -tol), then every upper one (<= tol).
    feet = len(plan.contact_names)
    keep = [2 * feet * frames.index(frame) + (c if kind == "lift-off" else feet + c) for frame, c, kind in changes]
    approach = SelectedRows("foot_approach", inner, np.array(keep, dtype=int))
    approach.labels = [f"{plan.contact_names[c]} vertical speed at its {kind} (frame {frame}): {'at most' if kind == 'touch-down' else 'at least'} {'' if kind == 'touch-down' else '-'}{tolerance * 1e3:g} mm/s" for frame, c, kind in changes]
    return approach
