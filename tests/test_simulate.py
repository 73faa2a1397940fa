"""Physics replay in MuJoCo: the planned motion is tracked, and the optimised forces are what make it so.

Tolerances are measured values with head room (see the README): on the manipulator, with the
optimised forces as feed-forward the hand passes within 0.09 mm of every target, PD alone misses
by about 14 mm; the four-bar arm tracks through MuJoCo's closed linkage; the servo quadruped walks
its cycle open loop on the ground without falling.

The replay tracks the problem's motion curve (`problem.motion_curve`), the curve everything else
reads. With the frame transcription that is a joint spline, which moves the quadruped's stance feet
by up to 2.4 mm between frames (into the ground next to a swing). Against the earlier reference
(inverse kinematics of interpolated feet, stance feet still to 0.01 mm) the walk tracks far worse:
base error 94 mm (was 7 mm), tilt 27 degrees (was 1.4), feet 46 mm (was 4.3 mm), mean r 0.22 (was
0.82) on the initial point; without feed-forward it now falls. The tolerances below follow those
measurements; the dense check (tests/test_verify.py) reports the feet leaving the ground.
"""

import numpy as np
import pytest

import comorph
from comorph.examples import bundled_spec
from comorph.replay.dense_dynamics import dense_dynamics
from comorph.replay.replay_reference import reference_forces, reference_motion
from comorph.replay.simulate import SimulationOptions, pearson, simulate
from conftest import FOURBAR_ARM

TRACKING_TOLERANCE_M = 0.5e-3  # hand to target at every frame, with feed-forward


@pytest.fixture(scope="module")
def points(manipulator, manipulator_x0):
    """The manipulator's initial point and a point 50 iterations into force-driven co-design."""
    # The paper's rule, whose designs keep off the stroke ends between frames; minimax designs
    # overrun a stroke by ~0.3 mm between frames (strokes are constrained at the frames only).
    result = comorph.optimize(manipulator, manipulator_x0, comorph.OptimizeOptions(mode=comorph.EditMode.FORCE, iterations=50, strategy=comorph.ForceStrategy.PAPER))
    assert manipulator.peak_actuator_force(result.x) < 0.9 * manipulator.peak_actuator_force(manipulator_x0)
    return {"initial": manipulator_x0, "optimised": result.x}


@pytest.fixture(scope="module")
def replays(manipulator, points):
    return {(label, ff): simulate(manipulator, x, SimulationOptions(feed_forward=ff)) for label, x in points.items() for ff in (True, False)}


@pytest.mark.parametrize("label", ["initial", "optimised"])
def test_replay_with_feed_forward_tracks_the_targets(replays, label):
    report = replays[label, True]
    assert not report.fell, report.fell_reason
    assert report.end_effector_error_max < TRACKING_TOLERANCE_M
    assert report.joint_error_max < 0.05  # rad; the redundant arm drifts a little in its null space
    assert report.stroke_violation_max == 0.0


@pytest.mark.parametrize("label", ["initial", "optimised"])
def test_feed_forward_matters(replays, label):
    """PD alone sags under the 5 kg payload: at least ten times the hand error."""
    with_forces, without = replays[label, True], replays[label, False]
    assert without.end_effector_error_max > 10 * with_forces.end_effector_error_max
    assert without.end_effector_error_max > 1e-3
    assert without.mean_correlation < with_forces.mean_correlation


@pytest.mark.parametrize("label", ["initial", "optimised"])
def test_simulated_forces_follow_the_predicted_profile(replays, label):
    report = replays[label, True]
    assert report.mean_correlation > 0.9
    for name, peak in report.peak_predicted_force.items():
        assert report.peak_simulated_force[name] == pytest.approx(peak, rel=0.1)


def test_replay_starts_on_the_plan_and_samples_every_frame(manipulator, points, replays):
    report = replays["initial", True]
    trace, plan = report.trace, manipulator.plan
    substeps = round(plan.dt / report.timestep)
    assert report.timestep <= 1e-3 and substeps * report.timestep == pytest.approx(plan.dt, rel=1e-12)
    assert np.allclose(trace.times[::substeps], plan.times, atol=1e-12)
    assert np.allclose(trace.q_reference[::substeps], manipulator.layout.q(points["initial"]), atol=1e-12)
    assert np.array_equal(trace.q[0], trace.q_reference[0])
    # The simulated hand at the frames is MuJoCo's site; comorph's kinematics of the simulated q agree.
    design = manipulator.robot.design_values
    ours = np.array([manipulator.robot.end_effector_positions(q, design).full().ravel() for q in trace.q[::substeps]])
    assert np.allclose(trace.end_effector, ours, atol=1e-12)


def test_a_weak_controller_without_feed_forward_falls(manipulator, points):
    report = simulate(manipulator, points["initial"], SimulationOptions(feed_forward=False, natural_frequency=2.0))
    assert report.fell and report.fell_reason
    assert report.joint_error_max > 0.3


def test_pearson_matches_numpy():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=50), rng.normal(size=50)
    assert pearson(a, b) == pytest.approx(np.corrcoef(a, b)[0, 1], rel=1e-12)
    assert np.isnan(pearson(np.ones(5), a[:5]))


# ---- the four-bar arm: the servo drives the shoulder through MuJoCo's closed linkage --------


@pytest.fixture(scope="module")
def fourbar_replays():
    problem = comorph.problem_from_spec(comorph.load_spec(FOURBAR_ARM))
    x0 = problem.initial_guess()
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(mode=comorph.EditMode.FORCE, iterations=30))
    assert problem.peak_actuator_force(result.x) < 0.9 * problem.peak_actuator_force(x0)
    points = {"initial": x0, "optimised": result.x}
    return {(label, ff): simulate(problem, x, SimulationOptions(feed_forward=ff)) for label, x in points.items() for ff in (True, False)}


@pytest.mark.parametrize("label", ["initial", "optimised"])
def test_fourbar_arm_replay_tracks_through_the_simulated_linkage(fourbar_replays, label):
    """The loop stays closed (MuJoCo's soft connect constraint opens by micrometres), MuJoCo's
    crank turns at comorph's servo angle, and the hand follows the plan."""
    report = fourbar_replays[label, True]
    assert not report.fell, report.fell_reason
    assert report.end_effector_error_max < 1e-3
    assert report.trace.loop_gap[0].max() < 1e-12 and abs(report.trace.servo_angle_gap[0]).max() < 1e-12
    assert report.loop_gap_max < 1e-4
    assert report.servo_angle_gap_max < 1e-3
    assert report.mean_correlation > 0.95
    for name, peak in report.peak_predicted_force.items():
        assert report.peak_simulated_force[name] == pytest.approx(peak, rel=0.15)
    without = fourbar_replays[label, False]
    assert without.end_effector_error_max > 10 * report.end_effector_error_max


# ---- the servo quadruped: open loop on the ground, no balance controller ---------------------


@pytest.fixture(scope="module")
def quadruped_problem():
    # the bundled walk, made for continuous time (the paper's 2 s frame walk tilts 27 degrees
    # with MuJoCo's soft default contacts and falls with the exported 1 ms ones)
    return comorph.problem_from_spec(comorph.load_spec(bundled_spec("quadruped_servo")))


@pytest.fixture(scope="module")
def quadruped_replays(quadruped_problem):
    problem = quadruped_problem
    x0 = problem.initial_guess()
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(mode=comorph.EditMode.FORCE, iterations=5))
    assert problem.peak_actuator_force(result.x) < problem.peak_actuator_force(x0)
    return {
        ("initial", True): simulate(problem, x0),
        ("initial", False): simulate(problem, x0, SimulationOptions(feed_forward=False)),
        ("optimised", True): simulate(problem, result.x),
    }


@pytest.mark.slow
@pytest.mark.parametrize("label", ["initial", "optimised"])
def test_servo_quadruped_walks_its_cycle_without_falling(quadruped_replays, quadruped_problem, label):
    report = quadruped_replays[label, True]
    robot = quadruped_problem.robot
    assert not report.fell, report.fell_reason
    assert report.timestep <= 1e-4  # contacts take the fine default step
    # Measured 1.5 mm and 0.1 degrees at the start (the paper's frame walk: 94 mm and 27 degrees).
    assert report.base_error_max < 0.01 and report.base_tilt_max < np.deg2rad(2)
    assert report.end_effector_error_max < 0.01  # measured 1.4 mm
    assert report.trace.base_height_ratio.min() > 0.9
    assert set(report.peak_simulated_force) == set(robot.actuator_names) == set(report.correlation)
    assert all(np.isfinite(list(report.correlation.values())))
    assert report.mean_correlation > 0.9  # measured 0.997 at the start (0.22 on the frame walk)
    assert np.allclose(report.trace.q[0], report.trace.q_reference[0], rtol=0, atol=1e-12)  # starts on the plan (through a quaternion)


def test_servo_quadruped_needs_its_feed_forward(quadruped_replays):
    """PD alone on the servos lets the slow continuous walk sag: measured 7.8 mm of base drift and
    1.1 degrees of tilt against 1.5 mm and 0.1 degrees with the forces, joints 28 mrad off
    against 1.8, torque correlation 0.75 against 0.997 (the paper's 2 s frame walk fell)."""
    with_forces, without = quadruped_replays["initial", True], quadruped_replays["initial", False]
    assert not with_forces.fell
    assert without.base_error_max > 3 * with_forces.base_error_max
    assert without.base_tilt_max > 5 * with_forces.base_tilt_max
    assert without.joint_error_max > 5 * with_forces.joint_error_max
    assert without.mean_correlation < with_forces.mean_correlation - 0.1


def test_legged_reference_is_the_motion_curve_and_passes_the_frames(quadruped_problem):
    """The replay tracks problem.motion_curve exactly (q and qd), through the planned q at every
    frame. Between frames the joint spline moves stance feet by up to 2.4 mm (measured), into the
    ground next to a swing: bounded here, flagged by the dense check."""
    problem = quadruped_problem
    robot, plan, x = problem.robot, problem.plan, problem.initial_guess()
    design = problem.layout.design(x)
    times = np.linspace(0.0, plan.times[-1], 601)
    q_reference, qd_reference = reference_motion(problem, x, times)
    q_curve, qd_curve, _ = problem.motion_curve(x).evaluate(times)
    assert np.array_equal(q_reference, q_curve) and np.array_equal(qd_reference, qd_curve)
    at_frames, _ = reference_motion(problem, x, plan.times)
    assert np.allclose(at_frames, problem.layout.q(x), rtol=0, atol=1e-9)
    feet = robot.end_effector_positions.map(len(times))(q_reference.T, design).full().T.reshape(len(times), -1, 3)
    stance = plan.stance()
    for c, foot in enumerate(plan.contact_names):
        k = robot.end_effector_names.index(foot)
        assert feet[:, k, 2].min() > -2.5e-3
        for i in range(plan.frames - 1):
            if stance[i, c] and stance[i + 1, c]:
                during = feet[(times >= plan.times[i]) & (times <= plan.times[i + 1]), k]
                assert np.abs(during - during[0]).max() < 2.5e-3


def test_the_feed_forward_is_the_curves_inverse_dynamics(manipulator, points):
    """The replay's feed-forward is Pinocchio's inverse dynamics of the motion curve at the physics
    steps (1 ms apart at most: exact there), and at the force nodes those are the optimised forces."""
    x = points["optimised"]
    report = simulate(manipulator, x, SimulationOptions(max_timestep=0.01))
    dense = dense_dynamics(manipulator, x, report.trace.times)
    assert np.allclose(report.trace.predicted_force, dense.actuator_force, rtol=0, atol=1e-9)
    at_nodes = reference_forces(manipulator, x, manipulator.node_times)
    scale = np.abs(manipulator.layout.tau(x)).max()
    assert np.abs(at_nodes - manipulator.layout.tau(x)).max() < 1e-6 * scale


def test_a_finer_replay_grid_interpolates_the_feed_forward_within_a_millisecond(manipulator, points):
    """Past 1 kHz the inverse dynamics are sampled every millisecond and linear between: off by
    far less than a newton from the exact forces at every 0.1 ms step."""
    x = points["optimised"]
    start, end = manipulator.node_times[0], manipulator.node_times[-1]
    times = np.linspace(start, end, round((end - start) / 1e-4) + 1)  # 0.1 ms apart
    exact = dense_dynamics(manipulator, x, times).actuator_force
    sampled = reference_forces(manipulator, x, times)
    assert np.abs(sampled - exact).max() < 1e-3 * np.abs(exact).max()
    assert not np.array_equal(sampled, exact)  # it did interpolate


@pytest.mark.parametrize("label", ["initial", "optimised"])
def test_an_arm_replay_tracks_its_curve_to_micro_radians(replays, label):
    """With the curve's inverse dynamics as feed-forward and the servo's velocity reference at the
    half steps of MuJoCo's semi-implicit integrator, the PD loop has almost nothing to correct: the
    joints stay within 0.1 mrad of the curve and the servos add under 1 % to the peak. (With the
    planned forces' straight lines between nodes and velocities read at the whole steps, the UR5
    fell 2.8 mrad behind and its replayed peak was 22 % above the prediction.)"""
    report = replays[label, True]
    assert report.joint_error_max < 1e-4
    assert report.peak_simulated == pytest.approx(max(report.peak_predicted_force.values()), rel=0.01)
