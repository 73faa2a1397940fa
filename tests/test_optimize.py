"""Algorithm 1 end to end: every accepted iteration is re-checked independently, from the spec
alone with a Pinocchio twin (pinocchio_reference), not with the problem's own residuals."""

import dataclasses
import importlib
from functools import cache

import numpy as np
import pytest

import comorph
from comorph import EditMode, ForceStrategy, OptimizeOptions, StopReason, optimize
from conftest import MANIPULATOR, MIXED_ARM, PRISMATIC_ARM, SPATIAL_ARM, TRANSCRIPTIONS, in_transcription, problem_in
from pinocchio_reference import SpecReference, assert_physical, between_node_times

optimize_module = importlib.import_module("comorph.solve.optimize")  # `comorph.solve.optimize` is the function


@cache
def layout_of(spec_path, transcription=None):
    """The problem of a spec (in its own transcription, or the one given), used only to read x (its
    variable layout, its nodes and its motion curve) and the plan's frames and dt."""
    spec = comorph.load_spec(spec_path)
    return comorph.problem_from_spec(spec if transcription is None else in_transcription(spec, transcription))


def independent_check(spec_path, x, transcription=None):
    """Check x from the spec alone (pinocchio_reference.assert_physical): every inequality from the
    spec's limits (joint limits, design bounds, strokes, servo ranges, toggle margins; with the
    Hermite curve the speed and force ratings too), the hand on its target at every frame, and the
    forces balancing the dynamics at every node (Pinocchio's RNEA of the spec-built twin equals the
    actuation of x's forces through moment arms from the spec's attachment points)."""
    spec = comorph.load_spec(spec_path)
    problem = layout_of(spec_path, transcription)
    assert all(np.array_equal(problem.plan.targets[name], targets) for name, targets in spec.task.targets.items())
    return assert_physical(problem, x, spec)


@pytest.mark.parametrize("transcription", TRANSCRIPTIONS)
@pytest.mark.parametrize("spec_path", [MANIPULATOR, SPATIAL_ARM, MIXED_ARM], ids=["manipulator", "spatial_arm", "mixed_arm"])
def test_force_driven_lowers_the_peak_and_every_iteration_is_valid(spec_path, transcription):
    problem = problem_in(spec_path, transcription)
    x0 = problem.initial_guess()
    accepted = []
    result = optimize(problem, x0, OptimizeOptions(iterations=25), on_iteration=lambda record, x: accepted.append((record, x.copy())))
    assert len(accepted) == len(result.history) > 0
    names = list(comorph.load_spec(spec_path).parameters)
    peaks = []
    for record, x in accepted:
        reference = independent_check(spec_path, x, transcription)
        # One actuator per joint: the forces follow from the motion. The record's peak is the peak of
        # the forces the twin's dynamics need at the nodes (the frames, with the frame transcription)
        # and, on the Hermite curve, at the check points between them: at the node and actuator it
        # names, or in the node spacing after that node.
        needed = np.abs(reference.required_forces(problem, x))
        between = np.abs(reference.required_forces(problem, x, between_node_times(problem))) if transcription == "hermite" else np.zeros((0, needed.shape[1]))
        peak = max(needed.max(), between.max(initial=0.0))
        assert record.peak_actuator_force == pytest.approx(peak, rel=1e-8)
        actuator = [a.name for a in reference.spec.actuators].index(record.peak_actuator)
        spacing = between.reshape(needed.shape[0] - 1, -1, needed.shape[1])[record.peak_frame, :, actuator] if len(between) and record.peak_frame < needed.shape[0] - 1 else np.zeros(0)
        assert max(needed[record.peak_frame, actuator], spacing.max(initial=0.0)) == pytest.approx(peak, rel=1e-8)
        assert record.design == pytest.approx(dict(zip(names, x[: len(names)])), rel=0, abs=0)
        peaks.append(peak)
    start = SpecReference(comorph.load_spec(spec_path))
    initial = max(np.abs(start.required_forces(problem, x0)).max(), np.abs(start.required_forces(problem, x0, between_node_times(problem))).max(initial=0.0))
    assert len(needed) == problem.layout.nodes  # every node: the collocation points too, with the Hermite curve
    assert peaks[-1] < initial and all(b < a for a, b in zip([initial, *peaks], peaks))


def test_force_driven_co_design_of_an_arm_with_prismatic_joints_re_checks_at_every_iteration():
    """Revolute and prismatic joints, linear motors along the prismatic ones and a linear actuator
    across the shoulder (so the forces do not follow from the motion alone), in the default
    continuous-time transcription: every accepted point holds for the spec-built Pinocchio twin
    (dynamics at every node, limits in metres on the prismatic joints, the motors' force and speed
    ratings), and the peak falls."""
    spec = comorph.load_spec(PRISMATIC_ARM)
    problem = comorph.problem_from_spec(spec)
    assert problem.transcription.has_derivative_knots and problem.robot.prismatic == [False, True, False, True, False]
    x0 = problem.initial_guess()
    accepted = []
    result = optimize(problem, x0, OptimizeOptions(iterations=4), on_iteration=lambda record, x: accepted.append((record, x.copy())))
    assert len(accepted) == len(result.history) == 4
    for _, x in accepted:
        assert_physical(problem, x, spec)
    assert [record.peak_actuator_force for record, _ in accepted] == sorted((record.peak_actuator_force for record, _ in accepted), reverse=True)
    assert result.history[-1].peak_actuator_force < problem.peak_actuator_force(x0)


def test_force_driven_step_changes_the_pinned_peak_by_the_requested_share(manipulator, manipulator_x0):
    forces = np.abs(manipulator.layout.tau(manipulator_x0))  # the paper's rule pins the largest node force
    frame, actuator = np.unravel_index(np.argmax(forces), forces.shape)
    result = optimize(manipulator, manipulator_x0, OptimizeOptions(iterations=1, strategy=ForceStrategy.PAPER))
    record = result.history[0]
    before = manipulator_x0[manipulator.layout.tau_index[frame, actuator]]
    after = result.x[manipulator.layout.tau_index[frame, actuator]]
    # The retraction re-solves forces, so the pinned force moves by -1 % up to the drift it corrects.
    assert after == pytest.approx(before * (1 - 0.01 * record.fraction), rel=1e-4)


def test_motion_only_keeps_the_design(manipulator, manipulator_x0):
    result = optimize(manipulator, manipulator_x0, OptimizeOptions(mode=EditMode.MOTION, iterations=15))
    assert np.array_equal(manipulator.layout.design(result.x), manipulator.layout.design(manipulator_x0))
    assert manipulator.peak_actuator_force(result.x) < manipulator.peak_actuator_force(manipulator_x0)
    independent_check(MANIPULATOR, result.x)


def test_parameter_driven_step_changes_the_parameter_by_exactly_the_request(manipulator, manipulator_x0):
    index = manipulator.robot.parameter_names.index("link1_length")
    values = [manipulator_x0[index]]
    result = optimize(
        manipulator, manipulator_x0, OptimizeOptions(mode=EditMode.PARAMETER, parameter="link1_length", delta=0.001, iterations=10),
        on_iteration=lambda record, x: values.append(x[index]),
    )
    assert len(result.history) == 10
    for record, before, after in zip(result.history, values, values[1:]):
        assert record.fraction == 1.0 and record.status == "full"
        assert after - before == pytest.approx(0.001, abs=1e-12)
    independent_check(MANIPULATOR, result.x)


def test_an_unreachable_request_takes_the_largest_reachable_fraction_and_says_so(manipulator, manipulator_x0):
    """link1_length may rise 0.10 m to its bound; ask for 0.25 m in one step."""
    result = optimize(manipulator, manipulator_x0, OptimizeOptions(mode=EditMode.PARAMETER, parameter="link1_length", delta=0.25, iterations=3))
    first = result.history[0]
    assert first.status == "partial" and 0.0 < first.fraction < 1.0
    assert "reachable" in first.message or "retraction" in first.message
    index = manipulator.robot.parameter_names.index("link1_length")
    assert result.x[index] <= manipulator.robot.design_upper[index] + 1e-12
    # Never a silent partial step: the recorded fraction is the change actually made.
    moved = first.design["link1_length"] - manipulator_x0[index]
    assert moved == pytest.approx(0.25 * first.fraction, rel=1e-9)


def test_a_parameter_at_its_bound_stops_with_a_reason(manipulator, manipulator_x0):
    result = optimize(manipulator, manipulator_x0, OptimizeOptions(mode=EditMode.PARAMETER, parameter="a1_base_x", delta=-0.2, iterations=5))
    assert result.stop_reason in (StopReason.UNREACHABLE, StopReason.STALLED)
    assert "a1_base_x" in result.message


def manipulator_with(parameter: str, value_from_upper: float) -> comorph.CoDesignProblem:
    """The manipulator with `parameter` started `value_from_upper` below its upper bound."""
    import yaml

    data = yaml.safe_load(MANIPULATOR.read_text())
    data["parameters"][parameter]["value"] = data["parameters"][parameter]["upper"] - value_from_upper
    return comorph.problem_from_spec(comorph.parse_spec(data))


@pytest.mark.parametrize(("room", "share"), [(0.0, 0.0), (5e-5, 0.0), (4e-4, 0.3)])
def test_an_edit_the_parameters_own_bound_limits_takes_its_share_without_a_search(monkeypatch, room, share):
    """A parameter `room` below its upper bound, asked for +1 mm: its own bound (less the 0.1 mm
    margin a step keeps) caps the share, with no reachability LP or fallback QP (on Tetrabot's
    continuous walk they took 50 s to find that none of it was possible)."""
    from comorph.solve import Linearization, solve_edit_step
    from comorph.solve.edit_step import EditRequest

    problem = manipulator_with("link1_length", room)
    x0 = problem.initial_guess()
    monkeypatch.setattr("comorph.solve.edit_step.largest_reachable_fraction", lambda *args: pytest.fail("searched for the reachable share"))
    monkeypatch.setattr("comorph.solve.edit_step.solve_qp_quietly", lambda *args, **kwargs: pytest.fail("fell back to Clarabel"))
    lin = Linearization.at(problem, x0)
    step = solve_edit_step(problem, lin, EditRequest.for_parameter(problem, "link1_length", 0.001))
    assert step.fraction == pytest.approx(share, abs=1e-9)
    index = problem.robot.parameter_names.index("link1_length")
    if share == 0.0:
        assert step.dx is None and "allow none of it: link1_length at its upper bound" in step.message
    else:
        assert step.dx[index] == pytest.approx(0.001 * share, abs=1e-12)
        assert x0[index] + step.dx[index] == pytest.approx(problem.robot.design_upper[index] - 1e-4, abs=1e-12)
        assert np.abs(lin.A1 @ step.dx + lin.r).max() < 1e-6 and (-(lin.g + lin.A2 @ step.dx)).max() <= 1e-7


def test_clarabel_gives_the_same_step_as_proxqp(manipulator, manipulator_x0):
    from comorph.solve import ForceDriven, Linearization, QPSolver, solve_edit_step

    lin = Linearization.at(manipulator, manipulator_x0)
    request = ForceDriven().request(manipulator, manipulator_x0)
    prox = solve_edit_step(manipulator, lin, request, solver=QPSolver.PROXQP)
    clarabel = solve_edit_step(manipulator, lin, request, solver=QPSolver.CLARABEL)
    assert prox.fraction == clarabel.fraction == 1.0
    assert np.allclose(prox.dx, clarabel.dx, atol=1e-6)
    # And the step satisfies the linearised equalities (paper eq. 21).
    assert np.abs(lin.A1 @ prox.dx + lin.r).max() < 1e-7


def test_a_start_off_the_manifold_is_refused(manipulator, manipulator_x0):
    x = manipulator_x0.copy()
    x[manipulator.layout.q_index[3, 0]] += 0.1
    with pytest.raises(comorph.ComorphError, match="starting point violates"):
        optimize(manipulator, x, OptimizeOptions(iterations=1))


def test_motion_mode_works_with_a_design_parameter_on_its_bound(manipulator):
    """After co-design parameters often sit on their bounds; motion-only steps must still go."""
    import yaml

    data = yaml.safe_load(MANIPULATOR.read_text())
    data["parameters"]["a2_base_x"]["value"] = data["parameters"]["a2_base_x"]["lower"]
    problem = comorph.problem_from_spec(comorph.parse_spec(data))
    x0 = problem.initial_guess()
    result = optimize(problem, x0, OptimizeOptions(mode=EditMode.MOTION, iterations=5))
    assert len(result.history) == 5
    assert problem.peak_actuator_force(result.x) < problem.peak_actuator_force(x0)
    assert_physical(problem, result.x)


def test_a_retraction_past_a_stroke_end_is_rejected_and_the_step_halved(manipulator, manipulator_x0, monkeypatch):
    """Lowering actuator 3's attachment on link 3 by 5 cm a step lengthens the actuator at the last
    frame toward the end of its stroke (0.41 m). The edit step keeps the linearised stroke 0.1 mm
    inside, but the length is convex in the attachment point, so after a large step the retracted
    point overshoots the stroke end by up to 7 mm: the optimiser must reject it and halve the step
    until the retracted point is inside. Every candidate the retraction returns is checked here
    against the spec's strokes and joint limits with the Pinocchio twin, independently of the
    problem's inequality sets."""
    parameter, delta = "a3_link3_z", -0.05
    index = manipulator.robot.parameter_names.index(parameter)
    retract = optimize_module.retract
    events = []  # ("candidate", x) for every retracted point, ("accepted", x) for every accepted one

    def recording_retract(problem, x):
        candidate = retract(problem, x)
        events.append(("candidate", candidate.copy()))
        return candidate

    monkeypatch.setattr(optimize_module, "retract", recording_retract)
    result = optimize(
        manipulator, manipulator_x0, OptimizeOptions(mode=EditMode.PARAMETER, parameter=parameter, delta=delta, iterations=4),
        on_iteration=lambda record, x: events.append(("accepted", x.copy())),
    )
    assert len(result.history) == 4, result.message
    spec = manipulator.robot.spec
    rejected_violations, before = [], manipulator_x0[index]
    share = 1.0  # the share of the request an iteration starts from: twice the last accepted one's
    for record in result.history:
        attempts = []
        while events[0][0] == "candidate":
            attempts.append(events.pop(0)[1])
        kind, accepted = events.pop(0)
        assert kind == "accepted" and attempts and np.array_equal(accepted, attempts[-1])  # the last candidate is the one kept
        independent_check(MANIPULATOR, accepted)
        changes = [x[index] - before for x in attempts]
        for x in attempts[:-1]:  # rejected: each one really crossed a spec limit
            violations = SpecReference(spec, manipulator.layout.design(x)).inequality_violations(manipulator, x)
            assert violations["strokes"] > 1e-9 or violations["joint limits"] > 1e-9, violations
            rejected_violations.append(max(violations.values()))
        # Each retry asks for half the share of the request the one before asked for (and may get
        # less, if the linearised constraints allow less); the record says what was taken.
        assert all(abs(change) <= abs(delta) * share * 0.5**k * (1 + 1e-9) for k, change in enumerate(changes))
        assert all(abs(later) < abs(earlier) for earlier, later in zip(changes, changes[1:]))
        assert record.fraction == pytest.approx(changes[-1] / delta, rel=1e-9)
        if len(attempts) > 1:
            assert record.fraction <= 0.5 * share and "retraction failed for larger steps" in record.message
        share = min(1.0, 2.0 * share * 0.5 ** (len(attempts) - 1))
        before = accepted[index]
    assert events == []
    assert len(rejected_violations) >= 3 and max(rejected_violations) > 1e-3  # the step really overshot, by millimetres


def test_a_continued_run_starts_from_the_stiffness_and_share_its_last_step_reached(manipulator, manipulator_x0):
    """What a resumed run does: the first iteration after a record accepted at 1/4 of its request
    with the design 100x stiffer starts at twice that share and a tenth of that stiffness; a fresh
    run starts from the whole request with the user's weights."""
    from comorph.solve.optimize import next_start, point_record

    fresh = optimize(manipulator, manipulator_x0, OptimizeOptions(iterations=1)).history[0]
    assert fresh.scale == 1.0 and fresh.design_stiffness == 1.0 and fresh.fraction == 1.0
    after = dataclasses.replace(point_record(manipulator, manipulator_x0, 7), design_stiffness=100.0, scale=0.25)
    assert next_start(after.design_stiffness, after.scale) == (10.0, 0.5)
    continued = optimize(manipulator, manipulator_x0, OptimizeOptions(iterations=1), after=after).history[0]
    assert continued.scale <= 0.5 and continued.fraction <= 0.5 and continued.design_stiffness >= 10.0
    assert "twice the last iteration's share" in continued.message or "retraction failed" in continued.message
