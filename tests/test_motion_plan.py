"""Finite-difference stencils: exact on quadratic motions, for any frame count and time step."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from comorph.plan import finite_difference_stencils


@settings(max_examples=50, deadline=None)
@given(
    frames=st.integers(min_value=3, max_value=40),
    dt=st.floats(min_value=1e-3, max_value=2.0),
    coefficients=st.tuples(*[st.floats(min_value=-5, max_value=5)] * 3),
)
def test_stencils_are_exact_on_quadratics(frames, dt, coefficients):
    a, b, c = coefficients
    t = np.arange(frames) * dt
    q = a + b * t + c * t**2
    index, velocity, acceleration = finite_difference_stencils(frames, dt)
    qd = np.sum(velocity * q[index], axis=1)
    qdd = np.sum(acceleration * q[index], axis=1)
    scale = 1 + abs(a) + abs(b) + abs(c)
    assert np.allclose(qd, b + 2 * c * t, atol=1e-7 * scale / dt)
    assert np.allclose(qdd, 2 * c, atol=1e-7 * scale / dt**2)


def test_each_frame_uses_three_neighbouring_frames_including_itself():
    index, _, _ = finite_difference_stencils(7, 0.1)
    for i, frames in enumerate(index):
        assert i in frames and frames.max() - frames.min() == 2
