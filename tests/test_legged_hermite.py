"""Legged plans in continuous time: a walk with every foot down between swings, a balance that
holds on both sides of every frame (the zero-moment point inside the support that the collocation
points next to it have), and a start that is valid at every collocation point."""

from __future__ import annotations

import copy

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
    dependent on the working ones: from unrefined solves its multiplier came out negative and it
    went in and out 300 times (5 s) before the fallback. Refined passes settle it."""
    import comorph.solve.minimax as minimax

    def no_fallback(*args, **kwargs):
        pytest.fail("the active set did not settle: fell back to the interior-point solver")

    monkeypatch.setattr(minimax, "solve_qp_quietly", no_fallback)
    spec = comorph.with_transcription(continuous_walk(SERVO, 4.0, 0.01), collocation=12)
    problem = comorph.problem_from_spec(spec)
    result = comorph.optimize(problem, problem.initial_guess(), comorph.OptimizeOptions(iterations=3))
    assert len(result.history) == 3
    assert problem.constraint_error(result.x) < 1e-6 and problem.inequality_violation(result.x) <= 1e-9
