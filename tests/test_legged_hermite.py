"""Legged plans in continuous time: a walk with every foot down between swings, a balance that
holds on both sides of every frame (the zero-moment point inside the support that the collocation
points next to it have), and a start that is valid at every collocation point."""

from __future__ import annotations

import copy
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

import comorph
from comorph.examples import bundled_spec
from comorph.model.robot import build_robot
from comorph.plan.balance import support_halfplanes
from comorph.plan.from_spec import plan_from_spec
from comorph.plan.gaits import gait_plan
from comorph.plan.inverse_kinematics import inverse_kinematics
from comorph.plan.motion_plan import MotionPlan
from comorph.problem.contact_sets import APPROACH_SPEED_TOLERANCE, STANCE_TOLERANCE, approach_funnel
from comorph.solve.edit_step import Linearization, inequality_margins
from comorph.solve.minimax import solve_minimax_step
from comorph.solve.restoration import is_valid_start, restore_by_qp_steps
from comorph.solve.retraction import project_motion, retract

SERVO = yaml.safe_load(bundled_spec("quadruped_servo", "paper.yaml").read_text())
LINEAR_SLOW = bundled_spec("quadruped_linear", "slow.yaml")


def continuous_walk(data: dict, duration: float, com_margin: float, directory=None) -> comorph.Spec:
    """The spec with its walk made for the continuous curve: a third of every foot's slot with all
    four feet down, the base balanced, the Hermite transcription."""
    data = copy.deepcopy(data)
    task = data["task"]
    task.update(duration=duration, transcription="hermite")
    task["gait"].update(four_foot_support=1 / 3, com_margin=com_margin)
    return comorph.parse_spec(data, directory=directory)


def test_four_foot_support_puts_every_foot_down_between_two_swings():
    gait = comorph.parse_spec(SERVO).task.gait.model_copy(update={"four_foot_support": 1 / 3})
    plan = gait_plan(gait, 13)
    stance = np.column_stack(list(plan.contacts.values()))
    assert (stance.sum(axis=1) >= 3).all() and (stance.sum(axis=1) == 4).sum() == 9  # each foot swings over frames 3k .. 3k + 2
    for i in range(1, 12):  # never one foot landing at the frame where the next one lifts
        lands = ~stance[i - 1] & stance[i]
        lifts = stance[i] & ~stance[i + 1]
        assert not (lands.any() and lifts.any())
    # Without it the walk hands over from one foot to the next at a single frame.
    plain = np.column_stack(list(gait_plan(gait.model_copy(update={"four_foot_support": 0.0}), 13).contacts.values()))
    assert (plain.sum(axis=1) == 4).sum() == 5 and any((~plain[i - 1] & plain[i]).any() and (plain[i] & ~plain[i + 1]).any() for i in range(1, 12))


@pytest.mark.parametrize("value", [1.0, -0.1, "a third"])
def test_four_foot_support_out_of_range_is_one_line_naming_the_field(value):
    data = copy.deepcopy(SERVO)
    data["task"]["gait"]["four_foot_support"] = value
    with pytest.raises(comorph.SpecError, match="four_foot_support") as error:
        comorph.parse_spec(data)
    assert "\n" not in str(error.value)


def test_a_hermite_balance_keeps_the_zero_moment_point_inside_the_support_on_both_sides_of_each_frame():
    spec = continuous_walk(SERVO, duration=4.0, com_margin=0.01)
    robot = build_robot(spec)
    plan = plan_from_spec(spec, robot=robot)
    q = inverse_kinematics(robot, plan, robot.design_values)
    com = np.array([robot.centre_of_mass(qi, robot.design_values).full().ravel() for qi in q])
    stance = np.column_stack([plan.contacts[name] for name in plan.contact_names])
    travel = com[-1] - com[0]
    N, g = plan.frames, 9.81
    for i in range(N):
        before = com[i - 1] if i > 0 else com[N - 2] - travel
        after = com[i + 1] if i < N - 1 else com[1] + travel
        zmp = com[i, :2] - com[i, 2] / g * ((after - 2 * com[i] + before) / plan.dt**2)[:2]
        # The feet down over both intervals next to the frame, where the collocation points are.
        down = stance[max(i - 1, 0) : i + 2].all(axis=0)
        feet = np.array([plan.targets[name][i, :2] for name, d in zip(plan.contact_names, down) if d])
        normals, offsets = support_halfplanes(feet)
        assert np.min(normals @ zmp - offsets) >= 0.01 - 1e-6


def test_a_slow_balanced_walk_starts_valid_at_every_collocation_point():
    """The servo quadruped's walk at 4 s a cycle with four-foot support: the IK start, its spline
    and the forces hold at the frames and at every collocation point, with no restoration."""
    problem = comorph.problem_from_spec(continuous_walk(SERVO, duration=4.0, com_margin=0.01))
    x0 = problem.initial_guess()
    assert problem.layout.nodes == 49
    assert problem.constraint_error(x0) < 1e-12 and problem.inequality_violation(x0) <= 1e-9


@pytest.mark.slow
def test_the_restoration_qp_steps_make_a_legged_start_valid_with_the_design_held():
    """The 90 kg linear-actuator quadruped's balanced continuous walk: its initial motion now holds
    at every collocation point (the shared-drive moment arm keeps its hip pairs apart); with the
    curve between a few frames bent off the dynamics (knot accelerations changed, as a spline that
    misses them would), the restoration's Newton QP steps (no IPOPT) bring it back onto every
    constraint with the design held. (Checked between the nodes too, the right hip pair's
    shared-drive moment arm dips to 2.35 mm there, below the default 3 mm: 2 mm here, so the test
    starts valid; that start alone is made valid by Run.from_spec's IPOPT restoration.)"""
    data = yaml.safe_load(LINEAR_SLOW.read_text())
    for actuator in data["actuators"]:
        actuator["min_moment_arm"] = 0.002
    problem = comorph.problem_from_spec(continuous_walk(data, duration=4.0, com_margin=0.03, directory=LINEAR_SLOW.parent))
    start = problem.initial_guess()
    assert is_valid_start(problem, start)
    x0 = start.copy()
    x0[problem.layout.a_index[3:6, 6:]] += 0.5  # rad/s^2 on every leg joint of frames 3-5
    assert problem.constraint_error(x0) > 1e-3
    x = restore_by_qp_steps(problem, x0)
    assert is_valid_start(problem, x)
    assert np.array_equal(problem.layout.design(x), problem.layout.design(x0))


def test_the_retraction_keeps_a_plan_scale_that_equal_bounds_hold():
    """Tetrabot's walk may stretch its plan in x and y but not in z (bounds 1 and 1): moving the
    curve and the forces onto the equalities leaves kappa_z exactly on its bound."""
    path = bundled_spec("tetrabot", "walking.yaml")
    data = yaml.safe_load(path.read_text())
    data["task"].update(frames=17, transcription="hermite")
    data["task"]["gait"]["four_foot_support"] = 0.25
    problem = comorph.problem_from_spec(comorph.parse_spec(data, directory=path.parent))
    x0 = problem.initial_guess()
    x = x0.copy()
    x[problem.layout.q_index[5:9, 6:]] += 1e-3  # a few frames' joints off the manifold
    y = project_motion(problem, x)
    assert problem.constraint_error(y) < 1e-10
    assert problem.layout.kappa(y)[2] == 1.0 and problem.layout.kappa(x0)[2] == 1.0


@pytest.mark.slow
def test_a_minimax_step_holds_rows_that_start_inside_their_margin_with_12_collocation_points():
    """At 12 points per interval a swing foot starts 0.08 mm up at the first collocation point after
    lift-off, inside the step's 0.1 mm margin: pushed out to it, the KKT answer missed its rows by 2e-7
    and no step was found; held where they are, the step is exact and its retraction valid."""
    spec = comorph.with_transcription(continuous_walk(SERVO, 4.0, 0.01), collocation=12)
    problem = comorph.problem_from_spec(spec)
    x = problem.initial_guess()
    assert is_valid_start(problem, x)
    lin = Linearization.at(problem, x)
    margins = inequality_margins(lin.g, lin.A2, lin.fixed)
    assert np.any(lin.g < margins)  # the case: rows inside their margin at a valid start
    step = solve_minimax_step(problem, lin, x, 0.01)
    assert step.dx is not None and step.fraction == 1.0, step.message
    assert np.abs(lin.A1 @ step.dx + lin.r).max() < 1e-6
    assert (lin.g + lin.A2 @ step.dx - np.minimum(margins, np.maximum(lin.g, 0.0))).min() > -1e-7
    candidate = retract(problem, x + step.dx)
    assert problem.constraint_error(candidate) < 1e-6 and problem.inequality_violation(candidate) <= 1e-9
    assert problem.peak_actuator_force(candidate) < problem.peak_actuator_force(x)


def test_the_active_set_settles_where_unrefined_passes_cycle(monkeypatch):
    """At 12 points per interval the servo walk's second minimax step has a band row nearly
    dependent on the working ones: the primal passes (add the most violated row, release the most
    negative multiplier) sent it in and out 300 times (5 s) before the fallback; the dual passes
    settle it. (The walk as it was recorded, without the approach funnel: with it, one of the
    three steps ends with working rows nearly spanned by the equalities, multipliers of 4e4, and
    an answer 9e-6 off the equalities, more than a step may be, and falls back.)"""
    import comorph.solve.minimax as minimax

    def no_fallback(*args, **kwargs):
        pytest.fail("the active set did not settle: fell back to the interior-point solver")

    monkeypatch.setattr(minimax, "solve_qp_quietly", no_fallback)
    spec = comorph.with_transcription(continuous_walk(SERVO, 4.0, 0.01), collocation=12)
    spec.task.swing_approach_jerk = 0.0
    problem = comorph.problem_from_spec(spec)
    result = comorph.optimize(problem, problem.initial_guess(), comorph.OptimizeOptions(iterations=3))
    assert len(result.history) == 3
    assert problem.constraint_error(result.x) < 1e-6 and problem.inequality_violation(result.x) <= 1e-9


def test_a_foot_carries_no_force_at_the_frame_where_it_lifts_off_or_touches_down():
    """On the curve a foot leaves the ground just after its lift-off frame, so its force must have
    fallen to zero there while it still stood (else the force between that frame and the next
    collocation point loads a foot in the air); a cyclic plan wraps around its last frame."""
    stance = {"a": np.array([1, 1, 0, 1, 1], dtype=bool), "b": np.array([0, 1, 1, 1, 0], dtype=bool)}
    plan = MotionPlan(frames=5, dt=0.1, targets={}, initial_pose=None, contacts=stance)
    assert np.array_equal(plan.continuous_support(), np.array([[1, 0], [0, 0], [0, 1], [0, 0], [1, 0]], dtype=bool))
    cyclic = MotionPlan(frames=5, dt=0.1, targets={}, initial_pose=None, contacts={"a": np.array([1, 1, 1, 0, 1], dtype=bool)}, cyclic=True)
    # Frame 0 is frame 4 one period on: the foot lands there from its swing over interval 3.
    assert cyclic.continuous_support()[:, 0].tolist() == [False, True, False, False, False]
    problem = comorph.problem_from_spec(bundled_spec("quadruped_servo"))
    layout, transcription = problem.layout, problem.transcription
    frames = transcription.node_of_frame
    carried = layout.contact_force_index[frames] >= 0  # (frames, feet, 3)
    assert np.array_equal(carried.all(axis=-1), problem.plan.continuous_support())
    # Each foot lifts off and lands once a cycle; lh_foot lifts off at frame 0, which is frame 12 too.
    assert (problem.plan.stance() & ~problem.plan.continuous_support()).sum() == 9


def test_the_stance_check_rows_are_the_feet_on_the_curve_between_the_collocation_points():
    """stance_between_points: at every check point inside a stance interval that is not a
    collocation point, the margins tolerance -+ (foot - foothold) of each coordinate, with the foot
    evaluated on the motion's own curve (QuinticTrajectory) independently of the rows' stencil."""
    problem = comorph.problem_from_spec(bundled_spec("quadruped_servo"))
    rows = next(s for s in problem.inequalities.sets if s.name == "stance_between_points")
    x = problem.initial_guess()
    rng = np.random.default_rng(3)
    x[problem.layout.a_index] += 0.2 * rng.standard_normal(problem.layout.a_index.shape)  # bend the curve between points
    design = problem.layout.design(x)
    plan, robot = problem.plan, problem.robot
    check_times = problem.transcription.refined(problem.check_refinement).node_times
    node_times = problem.transcription.node_times
    interval = np.minimum(np.searchsorted(plan.times, check_times, side="right") - 1, plan.frames - 2)
    inside = ~np.isclose(check_times[:, None], node_times[None, :], atol=1e-9).any(axis=1)
    curve = problem.motion_curve(x)
    q, _, _ = curve.evaluate(check_times)
    expected = []
    stance = plan.stance()
    for n in np.flatnonzero(inside):
        k = interval[n]
        for c, foot in enumerate(plan.contact_names):
            if stance[k, c] and stance[k + 1, c]:
                e = robot.end_effector_names.index(foot)
                point = robot.end_effector_positions(q[n], design).full().ravel()[3 * e : 3 * e + 3]
                offset = point - plan.targets[foot][k]
                expected.append(np.column_stack([STANCE_TOLERANCE + offset, STANCE_TOLERANCE - offset]).ravel())
    assert np.allclose(rows.calc(x), np.concatenate(expected), atol=1e-10)
    assert rows.calc(x).min() < 0.0 < rows.calc(problem.initial_guess()).min()  # the bent curve is caught, the start is not


def test_the_approach_funnel_grows_with_the_time_to_the_nearest_stance_node_wraps_around_and_is_capped():
    times = np.linspace(0.0, 1.0, 11)
    stance = np.zeros((11, 3), dtype=bool)
    stance[:3, 0] = True  # stands until 0.2 s
    stance[[0, 10], 1] = True  # stands only at the ends (the same instant of a cyclic plan)
    funnel = approach_funnel(stance, times, cyclic=False, jerk=0.6, cap=np.array([1.0, 0.01, 1.0]))
    assert funnel[:, 0] == pytest.approx(0.1 * np.maximum(times - 0.2, 0.0) ** 3)
    assert funnel[:, 1] == pytest.approx(np.minimum(0.1 * np.minimum(times, 1.0 - times) ** 3, 0.01))
    assert funnel[:, 1].max() == 0.01 and not funnel[:, 2].any()  # capped; a foot that never stands has none
    wrapped = approach_funnel(stance, times, cyclic=True, jerk=0.6, cap=np.array([1.0, 1.0, 1.0]))
    assert wrapped[:, 0] == pytest.approx(0.1 * np.minimum(np.maximum(times - 0.2, 0.0), 1.0 - times) ** 3)


def test_a_swing_foot_must_be_higher_the_further_it_is_from_its_lift_off_and_touch_down():
    """The servo walk (5 points per interval, 56 ms apart): every swing row's floor is the ground
    plus j t^3 / 6, t the time to the foot's nearest stance node, so the node before a touch-down
    asks for 0.29 mm at 10 m/s^3 (the initial motion has 0.71 mm there), and three times that
    funnel catches the initial swings 0.1-0.2 s from their lift-offs and touch-downs."""
    def problem_at(jerk):
        spec = comorph.load_spec(bundled_spec("quadruped_servo"))
        spec.task.swing_approach_jerk = jerk
        return comorph.problem_from_spec(spec)

    flat, funnel = problem_at(0.0), problem_at(10.0)
    x = flat.initial_guess()
    rows = [next(s for s in p.inequalities.sets if s.name == "swing_clearance") for p in (flat, funnel)]
    rise = rows[1].floor - rows[0].floor
    spacing = funnel.transcription.node_times[1]
    assert rise.min() == pytest.approx(10.0 * spacing**3 / 6) and rise.max() > 27 * rise.min()
    # The same point: each margin falls by exactly its floor's rise.
    assert rows[0].calc(x) - rows[1].calc(x) == pytest.approx(rise, abs=1e-12)
    assert is_valid_start(funnel, x)
    steep = problem_at(30.0)
    assert not is_valid_start(steep, x) and "swing clearance" in steep.tightest_inequality(x)


def test_a_foot_that_lands_moving_up_or_lifts_off_moving_down_is_caught():
    """foot_approach: one row per lift-off and touch-down of the walk, the foot's vertical speed on
    the motion's curve (a central difference of its height there, independently of the rows'
    stencil) against APPROACH_SPEED_TOLERANCE; the start holds them, a body that rises through a
    touch-down frame (the foot coming up from below the ground) and sinks through a lift-off does not."""
    problem = comorph.problem_from_spec(bundled_spec("quadruped_servo"))
    rows = next(s for s in problem.inequalities.sets if s.name == "foot_approach")
    plan, robot, layout = problem.plan, problem.robot, problem.layout
    stance = plan.stance()
    changes = [(k + 1, c, "touch-down") for k, c in zip(*np.nonzero(~stance[:-1] & stance[1:]))] + [(k, c, "lift-off") for k, c in zip(*np.nonzero(stance[:-1] & ~stance[1:]))]
    assert rows.rows == len(changes) == 8  # four feet, one swing each, none across the cycle's wrap
    x = problem.initial_guess()
    assert rows.calc(x).min() >= 0.0
    moved = x.copy()
    for frame, _, kind in changes:  # the whole body (and with it the feet) moving at the frame
        moved[layout.v_index[frame, 2]] += 0.02 if kind == "touch-down" else -0.02
    design, curve = layout.design(moved), problem.motion_curve(moved)

    def height(foot: str, t: float) -> float:
        q = curve.evaluate(np.array([t]))[0][0]
        return robot.end_effector_positions(q, design).full().ravel()[3 * robot.end_effector_names.index(foot) + 2]

    expected = {}
    for frame, c, kind in changes:
        before, after = max(plan.times[frame] - 1e-6, plan.times[0]), min(plan.times[frame] + 1e-6, plan.times[-1])  # one-sided at the ends
        speed = (height(plan.contact_names[c], after) - height(plan.contact_names[c], before)) / (after - before)
        expected[(frame, c)] = APPROACH_SPEED_TOLERANCE - speed if kind == "touch-down" else APPROACH_SPEED_TOLERANCE + speed
    margins = dict(zip(rows.labels, rows.calc(moved)))
    for (frame, c), margin in expected.items():
        label = next(label for label in rows.labels if label.startswith(f"{plan.contact_names[c]} ") and f"(frame {frame})" in label)
        assert margins[label] == pytest.approx(margin, abs=1e-5)
        assert margin < -0.015  # every one of them caught
    assert "touch-down" in problem.tightest_inequality(moved) or "lift-off" in problem.tightest_inequality(moved)


def test_the_contact_rows_between_frames_have_exact_derivatives_and_symbolic_twins():
    """The stance, swing and approach rows of a legged Hermite problem (2524 variables: directions, not every
    column, against central differences; the design columns one by one), and their SX expressions
    (the NLP's) equal to their values."""
    problem = comorph.problem_from_spec(bundled_spec("quadruped_servo"))
    rng = np.random.default_rng(7)
    x = problem.initial_guess() + 1e-3 * rng.standard_normal(problem.layout.size)
    symbol = ca.SX.sym("x", problem.layout.size)
    names = ("stance_contact", "stance_between_points", "swing_clearance", "foot_approach")
    sets = [s for s in (*problem.equalities.sets, *problem.inequalities.sets) if s.name in names]
    assert sorted(s.name for s in sets) == sorted(names)
    design = [np.eye(problem.layout.size)[k] for k in problem.layout.design_index]
    for rows in sets:
        J = rows.jacobian(x, problem.layout.size)
        for d in [rng.standard_normal(problem.layout.size) for _ in range(3)] + design:
            numeric = (rows.calc(x + 1e-6 * d) - rows.calc(x - 1e-6 * d)) / 2e-6
            assert np.abs(J @ d - numeric).max() <= 1e-6 * max(1.0, np.abs(numeric).max()), rows.name
        twin = ca.Function("rows", [symbol], [rows.expression(symbol)])
        assert np.allclose(twin(x).full().ravel(), rows.calc(x), rtol=0, atol=1e-12), rows.name


@pytest.mark.slow
def test_a_step_from_a_point_a_little_off_its_rows_is_not_rejected_for_missing_them_by_as_much():
    """The linear quadruped's continuous walk where a run stopped at 1351 N (82 iterations): its
    residuals are up to 4e-5 m (base tracking; accepted, E = 3.6e-8), and its KKT solves no
    longer refine below 1e-6, so every minimax step missed the linearised rows by 1.0e-6 and was
    rejected at every share down to 1.6 %. A step may miss them by as much as the point already
    does (the retraction removes both): it goes on lowering the peak."""
    problem = comorph.problem_from_spec(bundled_spec("quadruped_linear", "slow_continuous.yaml"))
    x = np.load(Path(__file__).parent / "data" / "linear_continuous_walk_at_1351N.npy")
    assert np.abs(problem.equalities.calc(x)).max() > 1e-5 and is_valid_start(problem, x)
    result = comorph.optimize(problem, x, comorph.OptimizeOptions(iterations=2))
    assert len(result.history) == 2, result.message
    assert problem.peak_actuator_force(result.x) < problem.peak_actuator_force(x) - 10.0
    assert is_valid_start(problem, result.x)


def tetrabot_continuous_walk() -> comorph.Spec:
    """Tetrabot's walk on the Hermite curve (examples/tetrabot/walking_continuous.yaml): 17 frames
    (so four-foot support puts every lift-off and touch-down on a frame), 5 collocation points per
    interval (README, "Motion in continuous time")."""
    return comorph.load_spec(bundled_spec("tetrabot", "walking_continuous.yaml"))


def test_a_point_whose_residual_lies_along_dependent_rows_gets_its_step_from_the_active_set(monkeypatch):
    """Tetrabot's continuous walk where a run spent minutes per iteration (19 iterations, 1.845 N m):
    6.4e-7 of the point's 6.9e-7 residual lies along dependent equality rows, which no step can
    meet. Refining against them drifted the active set's answer 0.0005 past an inequality, its
    passes cycled and Clarabel took 69 s. The passes solve for the part a step can meet; the
    step comes from the active set, within its rows."""
    problem = comorph.problem_from_spec(tetrabot_continuous_walk())
    x = np.load(Path(__file__).parent / "data" / "tetrabot_continuous_walk_at_1.85Nm.npy")
    assert x.shape == (problem.layout.size,), "the stored point no longer fits the problem: store one from a run of this spec"
    assert is_valid_start(problem, x) and problem.peak(x).force == pytest.approx(1.8454, abs=1e-4)
    monkeypatch.setattr("comorph.solve.minimax.solve_qp_quietly", lambda *args, **kwargs: pytest.fail("fell back to Clarabel"))
    lin = Linearization.at(problem, x)
    step = solve_minimax_step(problem, lin, x, 0.01, active_rows=set())
    assert step.dx is not None and step.fraction == 1.0, step.message
    assert np.abs(lin.r + lin.A1 @ step.dx).max() <= max(1e-6, np.abs(lin.r).max())
    assert (-(lin.g + lin.A2 @ step.dx)).max() <= 1e-7


@pytest.mark.parametrize(("stored", "peak", "rate"), [("1.90Nm", 1.9015, 0.01), ("1.83Nm", 1.8267, 0.0025)])
def test_a_step_whose_refined_passes_do_not_settle_is_the_regularised_answer(monkeypatch, stored, peak, rate):
    """Two later points of the same walk (iterations 15 and 19), where the active set cycled and
    Clarabel gave up after 26 s. A has 87 dependent rows and 335 singular values below 1e-5 (of
    893 at most): refinement moved the regularised answer 0.04 to meet 2e-7 of residual, past an
    inequality, and the passes cycled. At the first point the fixed plan scale had also drifted
    1.4e-11 past its bound, which made the QP infeasible (its two rows now both end on the bound);
    at the second the regularised answer missed A dz = b by 1.02e-6, more than max |r| = 9.5e-7
    allowed, because 8.5e-7 of b lies along the dependent rows. The step is the regularised
    answer, within every inequality and off the equalities only by what no step can meet."""
    problem = comorph.problem_from_spec(tetrabot_continuous_walk())
    x = np.load(Path(__file__).parent / "data" / f"tetrabot_continuous_walk_at_{stored}.npy")
    assert x.shape == (problem.layout.size,), "the stored point no longer fits the problem: store one from a run of this spec"
    assert is_valid_start(problem, x) and problem.peak(x).force == pytest.approx(peak, abs=1e-4)
    monkeypatch.setattr("comorph.solve.minimax.solve_qp_quietly", lambda *args, **kwargs: pytest.fail("fell back to Clarabel"))
    lin = Linearization.at(problem, x)
    step = solve_minimax_step(problem, lin, x, rate, active_rows=set())
    assert step.dx is not None and step.fraction == 1.0, step.message
    assert np.abs(lin.r + lin.A1 @ step.dx).max() <= 2.0 * max(1e-6, np.abs(lin.r).max())
    assert (-(lin.g + lin.A2 @ step.dx)).max() <= 1e-7


def test_an_inequality_the_projection_would_break_is_held_where_the_step_put_it(monkeypatch):
    """Iteration 20 of the continuous walk: the 1 % step puts the back knee's curve hull on its
    0.1 mrad margin (the hull is linear in the knots, so x + dx has it exactly), and projecting onto
    the equalities alone moved the knots 1.0 mrad past the limit, so every step of the run from
    there was halved to an eighth. Held where the step put it, the retracted point is valid."""
    problem = comorph.problem_from_spec(tetrabot_continuous_walk())
    x = np.load(Path(__file__).parent / "data" / "tetrabot_continuous_walk_at_1.81Nm.npy")
    assert x.shape == (problem.layout.size,), "the stored point no longer fits the problem: store one from a run of this spec"
    assert is_valid_start(problem, x) and problem.peak(x).force == pytest.approx(1.8085, abs=1e-4)
    lin = Linearization.at(problem, x)
    step = solve_minimax_step(problem, lin, x, 0.01, active_rows=set())
    assert step.dx is not None and step.fraction == 1.0, step.message
    start = problem.inequalities.calc(x + step.dx)
    with monkeypatch.context() as holding_none:
        holding_none.setattr("comorph.solve.retraction.HOLD_ROUNDS", 0)
        alone = problem.inequalities.calc(project_motion(problem, x + step.dx))
    worst = int(np.argmin(np.where(start >= 0.0, alone, np.inf)))  # what the projection did alone
    assert alone[worst] < -5e-4 and "back_knee position" in problem.inequality_row_label(worst), problem.inequality_row_label(worst)
    retracted = project_motion(problem, x + step.dx)
    assert problem.inequality_violation(retracted) == 0.0 and problem.constraint_error(retracted) < 1e-9
    assert np.array_equal(problem.layout.design(retracted), problem.layout.design(x + step.dx))
    assert problem.peak(retracted).force < problem.peak(x).force


@pytest.mark.slow
def test_the_servo_walks_end_game_settles_in_the_active_set(monkeypatch):
    """The bundled servo walk at iteration 214 of its default run (x stored): every minimax QP
    there (2524 variables, 17 003 inequality rows) made the primal passes cycle, and Clarabel
    took 60-120 s a QP and stopped at its iteration limit. Rows nearly spanned by the equalities
    (swing feet next to a lift-off) and nearly parallel rows (neighbouring collocation points)
    are what the dual passes settle; the step still lowers the peak and lands on the manifold."""
    import comorph.solve.minimax as minimax

    def no_fallback(*args, **kwargs):
        pytest.fail("the active set did not settle: fell back to the interior-point solver")

    monkeypatch.setattr(minimax, "solve_qp_quietly", no_fallback)
    problem = comorph.problem_from_spec(bundled_spec("quadruped_servo"))
    x = np.load(Path(__file__).parent / "data" / "servo_walk_end_game.npy")
    result = comorph.optimize(problem, x, comorph.OptimizeOptions(iterations=2))
    assert len(result.history) == 2 and all(record.status == "full" for record in result.history)
    assert problem.peak_actuator_force(result.x) < problem.peak_actuator_force(x)
    assert problem.constraint_error(result.x) < 1e-6 and problem.inequality_violation(result.x) <= 1e-9
