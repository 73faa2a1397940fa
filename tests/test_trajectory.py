"""The continuous-time motion: a C2 piecewise quintic Hermite curve, its collocation nodes and stencils."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from comorph.plan.trajectory import Collocation, QuinticTrajectory, bernstein_weights, hermite_jerk_weights, hermite_weights


def random_trajectory(rng, frames=6, coordinates=2, uniform=False):
    steps = np.full(frames - 1, 0.1) if uniform else rng.uniform(0.05, 0.5, frames - 1)
    times = 0.3 + np.concatenate([[0.0], np.cumsum(steps)])
    q, v, a = (rng.uniform(-1, 1, (frames, coordinates)) for _ in range(3))
    return QuinticTrajectory(times, q, 5 * v, 20 * a)


def assert_matches_central_differences(trajectory, t):
    """qd, qdd, jerk against central differences of q, qd, qdd (a step far below the shortest interval).

    Across a knot the jerk jumps, which leaves an O(step) error in the difference of qd: the step is
    small enough for that to stay below the tolerance. The jerk is only checked inside intervals.
    """
    h_min = np.diff(trajectory.times).min()
    step = 1e-7 * h_min
    t = np.clip(t, trajectory.times[0] + step, trajectory.times[-1] - step)
    _, qd, qdd = trajectory.evaluate(t)
    plus, minus = trajectory.evaluate(t + step), trajectory.evaluate(t - step)
    _, dense_qd, dense_qdd = trajectory.sample(20 / h_min)[1:]
    for derivative, exact, scale in ((0, qd, dense_qd), (1, qdd, dense_qdd)):
        difference = (plus[derivative] - minus[derivative]) / (2 * step)
        assert np.allclose(difference, exact, rtol=0, atol=1e-5 * (1 + np.abs(scale).max()))
    distance_to_knot = np.abs(t[:, None] - trajectory.times[None, :]).min(axis=1)
    inside = t[distance_to_knot > 2 * step]
    jerk_difference = (trajectory.evaluate(inside + step)[2] - trajectory.evaluate(inside - step)[2]) / (2 * step)
    jerk = trajectory.jerk(inside)
    assert np.allclose(jerk_difference, jerk, rtol=0, atol=1e-5 * (1 + np.abs(jerk).max()))


def times_at_and_around_knots(rng, times, random_count=40):
    offsets = np.array([-1e-3, -1e-7, 0.0, 1e-7, 1e-3]) * np.diff(times).min()
    around = (times[:, None] + offsets[None, :]).ravel()
    return np.concatenate([rng.uniform(times[0], times[-1], random_count), around])


# (a) derivatives against finite differences


def test_derivatives_match_central_differences_at_random_times_and_around_knots():
    rng = np.random.default_rng(0)
    for uniform in (True, False):
        trajectory = random_trajectory(rng, frames=7, coordinates=3, uniform=uniform)
        assert_matches_central_differences(trajectory, times_at_and_around_knots(rng, trajectory.times))


# (b) knot interpolation


def test_knot_values_are_interpolated_exactly():
    trajectory = random_trajectory(np.random.default_rng(1), frames=9, coordinates=3)
    q, qd, qdd = trajectory.evaluate(trajectory.times)
    np.testing.assert_allclose(q, trajectory.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd, trajectory.v, rtol=0, atol=1e-12 * np.abs(trajectory.v).max())
    np.testing.assert_allclose(qdd, trajectory.a, rtol=0, atol=1e-12 * np.abs(trajectory.a).max())


def test_weights_at_the_interval_ends_pick_the_knot_variables():
    for h in (0.01, 0.3, 7.0):
        for end, offset in ((0.0, 0), (1.0, 3)):
            for derivative, weights in enumerate(hermite_weights(end, h)):
                np.testing.assert_allclose(weights, np.eye(6)[offset + derivative], atol=1e-12)


# (c) C2 continuity


def test_curve_is_c2_across_knots_and_only_the_jerk_jumps():
    trajectory = random_trajectory(np.random.default_rng(2), frames=6, coordinates=2)

    def knots(interval):  # [q_k, v_k, a_k, q_{k+1}, v_{k+1}, a_{k+1}] of the first coordinate
        return trajectory.knot_vector()[3 * interval : 3 * interval + 6, 0]

    for k in range(1, trajectory.frames - 1):
        q, v, a = trajectory.q[k], trajectory.v[k], trajectory.a[k]
        left_h, right_h = np.diff(trajectory.times)[k - 1], np.diff(trajectory.times)[k]
        left = [w @ knots(k - 1) for w in hermite_weights(1.0, left_h)]
        right = [w @ knots(k) for w in hermite_weights(0.0, right_h)]
        np.testing.assert_allclose(left, [q[0], v[0], a[0]], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(right, [q[0], v[0], a[0]], rtol=1e-12, atol=1e-12)
        left_jerk = hermite_jerk_weights(1.0, left_h) @ knots(k - 1)
        right_jerk = hermite_jerk_weights(0.0, right_h) @ knots(k)
        assert abs(left_jerk - right_jerk) > 1e-6  # random knots: the jerk is free to jump
        # Limits through evaluate(): both sides within a hair of the knot.
        epsilon = 1e-12 * right_h
        before, after = trajectory.evaluate(trajectory.times[k] - epsilon), trajectory.evaluate(trajectory.times[k] + epsilon)
        for derivative, scale in enumerate((1.0, np.abs(trajectory.v).max(), np.abs(trajectory.a).max())):
            np.testing.assert_allclose(before[derivative], after[derivative], rtol=0, atol=1e-6 * scale)


# (d) polynomial reproduction


def polynomial_trajectory(coefficients, times):
    """Knot values from the polynomial sum c_p t^p, and the polynomial itself with its derivatives."""
    p = np.polynomial.Polynomial(coefficients)
    derivatives = [p.deriv(d) if d else p for d in range(4)]
    knots = [d(times)[:, None] for d in derivatives[:3]]
    return QuinticTrajectory(times, *knots), derivatives


@pytest.mark.parametrize("times", [np.array([0.3, 1.1]), np.array([-0.5, -0.2, 0.4, 0.45, 1.3])], ids=["one interval", "non-uniform knots"])
def test_polynomials_up_to_degree_five_are_reproduced(times):
    rng = np.random.default_rng(3)
    t = np.concatenate([rng.uniform(times[0], times[-1], 50), times])
    for degree in range(6):
        trajectory, derivatives = polynomial_trajectory(rng.uniform(-2, 2, degree + 1), times)
        values = (*trajectory.evaluate(t), trajectory.jerk(t))
        for value, exact in zip(values, derivatives):
            np.testing.assert_allclose(value[:, 0], exact(t), rtol=1e-10, atol=1e-10)


# (e) stencils


@pytest.mark.parametrize("points_per_interval", [0, 1, 3, 7])
def test_stencil_weights_reproduce_evaluate_at_the_nodes(points_per_interval):
    trajectory = random_trajectory(np.random.default_rng(4), frames=5, coordinates=3)
    collocation = Collocation(trajectory.times, points_per_interval)
    stencil = collocation.stencil()
    x = trajectory.knot_vector()
    assert stencil.index.shape == stencil.position.shape == (collocation.n_nodes, 6)
    assert stencil.index.min() == 0 and stencil.index.max() == 3 * trajectory.frames - 1
    expected = trajectory.evaluate(collocation.times)
    for weights, exact in zip(stencil[1:], expected):
        np.testing.assert_allclose(np.einsum("ns,nsj->nj", weights, x[stencil.index]), exact, rtol=1e-12, atol=1e-12 * np.abs(exact).max())
    # Frame nodes pick the knot's own variables: q_j -> 3j, v_j -> 3j + 1, a_j -> 3j + 2.
    for frame, node in enumerate(collocation.node_of_frame):
        for derivative, weights in enumerate(stencil[1:]):
            assert stencil.index[node, np.argmax(weights[node])] == 3 * frame + derivative
    rebuilt = QuinticTrajectory.from_knot_vector(trajectory.times, x)
    assert np.array_equal(rebuilt.q, trajectory.q) and np.array_equal(rebuilt.v, trajectory.v) and np.array_equal(rebuilt.a, trajectory.a)


# (f) initial guess from positions


def test_from_positions_on_a_periodic_signal_is_cyclic_and_close_to_the_derivatives():
    times = np.linspace(0.0, 1.0, 21)
    omega = 2 * np.pi
    q = np.column_stack([np.sin(omega * times), times + np.sin(omega * times)])  # a joint and a travelling base
    trajectory = QuinticTrajectory.from_positions(times, q, cyclic=True)
    np.testing.assert_array_equal(trajectory.q, q)
    velocity = omega * np.cos(omega * times)
    np.testing.assert_allclose(trajectory.v, np.column_stack([velocity, 1 + velocity]), atol=0.02 * omega)
    acceleration = -(omega**2) * np.sin(omega * times)
    np.testing.assert_allclose(trajectory.a, np.column_stack([acceleration, acceleration]), atol=0.03 * omega**2)
    assert np.array_equal(trajectory.v[0], trajectory.v[-1]) and np.array_equal(trajectory.a[0], trajectory.a[-1])
    # The curve closes smoothly: q repeats up to the drift, qd and qdd repeat.
    q_ends, qd_ends, qdd_ends = trajectory.evaluate(times[[0, -1]])
    np.testing.assert_allclose(q_ends[1] - q_ends[0], [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(qd_ends[1] - qd_ends[0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(qdd_ends[1] - qdd_ends[0], [0.0, 0.0], atol=1e-10)


def test_from_positions_reproduces_the_cubic_spline():
    rng = np.random.default_rng(5)
    times = np.sort(rng.uniform(0, 2, 9))
    q = rng.uniform(-1, 1, (9, 2))
    trajectory = QuinticTrajectory.from_positions(times, q, cyclic=False)
    spline = CubicSpline(times, q, axis=0, bc_type="not-a-knot")
    t = rng.uniform(times[0], times[-1], 100)
    for derivative, value in enumerate(trajectory.evaluate(t)):
        np.testing.assert_allclose(value, spline(t, derivative), rtol=1e-9, atol=1e-9 * np.abs(spline(t, derivative)).max())


@pytest.mark.parametrize("cyclic", [False, True])
def test_from_positions_with_two_frames_is_a_straight_line(cyclic):
    trajectory = QuinticTrajectory.from_positions([0.0, 0.5], [[1.0, 2.0], [2.0, 2.0]], cyclic)
    np.testing.assert_allclose(trajectory.v, [[2.0, 0.0], [2.0, 0.0]])
    np.testing.assert_allclose(trajectory.a, 0.0)
    _, q, qd, qdd = trajectory.sample(100)
    np.testing.assert_allclose(q[:, 0], 1 + 2 * np.linspace(0, 0.5, 51))
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)


def test_sample_covers_both_ends_at_the_rate():
    trajectory = random_trajectory(np.random.default_rng(6), frames=4, coordinates=1, uniform=True)
    t, q, qd, qdd = trajectory.sample(1000.0)
    assert t[0] == trajectory.times[0] and t[-1] == trajectory.times[-1]
    assert len(t) == 301 and np.allclose(np.diff(t), 1e-3)
    assert q.shape == qd.shape == qdd.shape == (301, 1)


# (g) collocation nodes


def test_collocation_nodes_are_the_frames_plus_interior_points():
    times = np.array([0.0, 0.1, 0.25, 0.3, 0.6])
    frames = collocation_frames = Collocation(times, 0)
    assert np.array_equal(frames.times, times) and frames.is_frame.all()
    assert np.array_equal(collocation_frames.node_of_frame, np.arange(5))
    collocation = Collocation(times)  # 3 interior points by default
    assert collocation.n_nodes == 4 * len(times) - 3 == len(collocation.times)
    assert np.array_equal(collocation.frame_of_node[collocation.node_of_frame], np.arange(len(times)))
    assert np.array_equal(collocation.times[collocation.node_of_frame], times)
    assert collocation.is_frame.sum() == len(times) and np.all(collocation.frame_of_node[~collocation.is_frame] == -1)
    assert np.all(np.diff(collocation.times) > 0)
    assert collocation.interval[-1] == len(times) - 2 and collocation.s[-1] == 1.0
    np.testing.assert_allclose(collocation.s[1:4], [0.25, 0.5, 0.75])
    np.testing.assert_allclose(collocation.times[1:4], [0.025, 0.05, 0.075])
    uniform = Collocation.uniform(5, 0.1, 2)
    assert uniform.n_nodes == 13 and np.allclose(uniform.knot_times, np.arange(5) * 0.1)


# (h) bad inputs


@pytest.mark.parametrize(
    "make, argument",
    [
        (lambda: Collocation([0.0]), "knot_times"),
        (lambda: Collocation([0.0, 0.2, 0.1]), "knot_times"),
        (lambda: Collocation([0.0, 0.1, 0.1]), "knot_times"),
        (lambda: Collocation([0.0, np.nan]), "knot_times"),
        (lambda: Collocation([[0.0, 0.1]]), "knot_times"),
        (lambda: Collocation([0.0, 0.1], -1), "points_per_interval"),
        (lambda: Collocation([0.0, 0.1], 51), "points_per_interval"),
        (lambda: Collocation([0.0, 0.1], 2.0), "points_per_interval"),
        (lambda: Collocation([0.0, 0.1], True), "points_per_interval"),
        (lambda: Collocation.uniform(1, 0.1), "frames"),
        (lambda: Collocation.uniform(3, 0.0), "dt"),
        (lambda: QuinticTrajectory([0.0, 0.1], np.zeros((2, 1)), np.zeros((3, 1)), np.zeros((2, 1))), "v"),
        (lambda: QuinticTrajectory([0.0, 0.1], np.zeros(2), np.zeros(2), np.zeros(2)), "q"),
        (lambda: QuinticTrajectory([0.0, 0.1], np.zeros((2, 1)), np.zeros((2, 2)), np.zeros((2, 1))), "q, v, a"),
        (lambda: QuinticTrajectory([0.1, 0.0], np.zeros((2, 1)), np.zeros((2, 1)), np.zeros((2, 1))), "times"),
        (lambda: QuinticTrajectory.from_positions([0.0, 0.1, 0.2], np.zeros((2, 1)), cyclic=False), "q"),
        (lambda: QuinticTrajectory.from_knot_vector([0.0, 0.1], np.zeros(5)), "x"),
        (lambda: hermite_weights(0.5, 0.0), "h"),
    ],
)
def test_bad_inputs_raise_a_one_line_error_naming_the_argument(make, argument):
    with pytest.raises(ValueError, match=f"^{argument}: ") as error:
        make()
    assert "\n" not in str(error.value)


def test_evaluate_refuses_to_extrapolate_but_clips_a_rounding_error():
    trajectory = random_trajectory(np.random.default_rng(7), frames=3, coordinates=1)
    start, end = trajectory.times[0], trajectory.times[-1]
    for t in (start - 1e-3, end + 1e-3, np.nan):
        with pytest.raises(ValueError, match="^t: "):
            trajectory.evaluate(np.array([start, t]))
    q = trajectory.evaluate(np.array([start - 1e-14, end + 1e-14]))[0]
    np.testing.assert_allclose(q, trajectory.q[[0, -1]], atol=1e-12)
    with pytest.raises(ValueError, match="^rate_hz: "):
        trajectory.sample(0.0)


# (i) properties over random knot times and values


knot_count = st.shared(st.integers(min_value=2, max_value=8), key="frames")
finite = st.floats(min_value=-10, max_value=10, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(
    steps=knot_count.flatmap(lambda n: st.lists(st.floats(min_value=0.02, max_value=3.0), min_size=n - 1, max_size=n - 1)),
    values=knot_count.flatmap(lambda n: st.lists(finite, min_size=3 * n, max_size=3 * n)),
    start=st.floats(min_value=-5, max_value=5),
    seed=st.integers(min_value=0, max_value=2**16),
)
def test_random_curves_interpolate_their_knots_and_match_finite_differences(steps, values, start, seed):
    times = start + np.concatenate([[0.0], np.cumsum(steps)])
    trajectory = QuinticTrajectory.from_knot_vector(times, np.array(values))
    q, qd, qdd = trajectory.evaluate(times)
    for value, knot in ((q, trajectory.q), (qd, trajectory.v), (qdd, trajectory.a)):
        np.testing.assert_allclose(value, knot, rtol=0, atol=1e-12 * (1 + np.abs(knot).max()))
    assert_matches_central_differences(trajectory, times_at_and_around_knots(np.random.default_rng(seed), times, random_count=10))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2), st.floats(0.01, 3.0), st.lists(st.floats(-10, 10), min_size=6, max_size=6))
def test_bezier_control_points_hold_the_curve_and_meet_it_at_the_ends(derivative, h, knots):
    """The Bernstein coefficients of an interval's position, velocity or acceleration contain the
    curve (convex hull) and equal it at both ends."""
    knots = np.array(knots)
    control = bernstein_weights(h, derivative) @ knots
    curve = hermite_weights(np.linspace(0.0, 1.0, 1001), h)[derivative] @ knots
    size = 1e-9 * (1.0 + np.abs(control).max())
    assert control.shape == (6 - derivative,)
    assert control.min() - size <= curve.min() and curve.max() <= control.max() + size
    assert control[0] == pytest.approx(curve[0], abs=size) and control[-1] == pytest.approx(curve[-1], abs=size)


def test_bezier_weights_refuse_a_jerk():
    with pytest.raises(ValueError, match="derivative"):
        bernstein_weights(0.1, 3)
