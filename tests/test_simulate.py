"""Physics replay in MuJoCo: the planned motion is tracked, and the optimised forces are what make it so.

Tolerances are measured values with head room (see the README): with the optimised forces as
feed-forward the hand passes within 0.06 mm of every target; PD alone misses by about 4 mm.
"""

import numpy as np
import pytest

import comorph
from comorph.results.simulate import SimulationOptions, pearson, simulate

TRACKING_TOLERANCE_M = 0.5e-3  # hand to target at every frame, with feed-forward


@pytest.fixture(scope="module")
def points(manipulator, manipulator_x0):
    """The manipulator's initial point and a point 50 iterations into force-driven co-design."""
    # The paper's rule, whose designs keep off the stroke ends between frames; minimax designs
    # overrun a stroke by ~0.3 mm between frames (strokes are constrained at the frames only).
    result = comorph.optimize(manipulator, manipulator_x0, comorph.OptimizeOptions(mode=comorph.EditMode.FORCE, iterations=50, strategy=comorph.ForceStrategy.PAPER))
    assert manipulator.peak_actuator_force(result.x)[0] < 0.9 * manipulator.peak_actuator_force(manipulator_x0)[0]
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
