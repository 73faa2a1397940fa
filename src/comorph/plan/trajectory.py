"""The motion in continuous time: a piecewise quintic Hermite curve per joint coordinate.

Knots are the task's frames t_0 < ... < t_{N-1} (any spacing). Each knot j carries q_j, v_j = qd(t_j)
and a_j = qdd(t_j). On interval k = [t_k, t_{k+1}] of length h, with s = (t - t_k) / h in [0, 1],

    q(t) = H0(s) q_k + H1(s) h v_k + H2(s) h^2 a_k + H3(s) q_{k+1} + H4(s) h v_{k+1} + H5(s) h^2 a_{k+1},

with the six quintic Hermite basis polynomials H0..H5. Why this basis: the knot values are the
variables (per-frame task tracking stays per frame), the curve is C2 (the acceleration, hence the
equation of motion, is defined at every knot; a cubic Hermite curve jumps there), and each interval
depends only on its two knots, so Jacobians are banded (an interpolating C2 cubic spline is global).
Constraints are enforced at collocation nodes: every frame plus evenly spaced points inside each
interval (`Collocation`), each node a fixed linear stencil over six knot variables.

Knot-variable numbering used by `Collocation.stencil` and `QuinticTrajectory.knot_vector`: knot j
has q_j -> 3j, v_j -> 3j + 1, a_j -> 3j + 2, so interval k uses the contiguous variables 3k .. 3k + 5,
in the weights' order [q_k, v_k, a_k, q_{k+1}, v_{k+1}, a_{k+1}].
"""

from dataclasses import dataclass
from math import comb
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline

# Rows: the basis functions H0..H5 (multiplying q_k, h v_k, h^2 a_k, q_{k+1}, h v_{k+1}, h^2 a_{k+1});
# columns: coefficients of s^0 .. s^5.
_HERMITE = np.array(
    [
        [1.0, 0.0, 0.0, -10.0, 15.0, -6.0],
        [0.0, 1.0, 0.0, -6.0, 8.0, -3.0],
        [0.0, 0.0, 0.5, -1.5, 1.5, -0.5],
        [0.0, 0.0, 0.0, 10.0, -15.0, 6.0],
        [0.0, 0.0, 0.0, -4.0, 7.0, -3.0],
        [0.0, 0.0, 0.0, 0.5, -1.0, 0.5],
    ]
)
_H_POWER = np.array([0, 1, 2, 0, 1, 2])  # the power of h scaling each knot variable (q: 1, v: h, a: h^2)
_POWERS = np.arange(6)
MAX_POINTS_PER_INTERVAL = 50
_TIME_TOLERANCE = 1e-9  # relative to the duration: how far outside [t_0, t_{N-1}] evaluate() still clips


def _weights(s, h, derivative: int) -> np.ndarray:
    """d^derivative q / dt^derivative as weights (..., 6) over [q_k, v_k, a_k, q_{k+1}, v_{k+1}, a_{k+1}]."""
    s, h = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(h, dtype=float))
    if not np.all(np.isfinite(h) & (h > 0)):
        raise ValueError("h: interval lengths must be finite and positive; pass t_{k+1} - t_k of increasing knot times")
    # d^d/ds^d s^p = p! / (p - d)! s^(p - d) for p >= d, else 0.
    falling = np.array([np.prod(np.arange(p - derivative + 1, p + 1)) if p >= derivative else 0.0 for p in _POWERS])
    monomials = falling * s[..., None] ** np.maximum(_POWERS - derivative, 0)
    # Basis in s times the knot scaling h^power, times the chain rule 1/h^derivative.
    return (monomials @ _HERMITE.T) * h[..., None] ** (_H_POWER - derivative)


def hermite_weights(s, h) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, velocity, acceleration) weights, each (..., 6), at s = (t - t_k) / h on an interval of length h.

    Over the knot variables [q_k, v_k, a_k, q_{k+1}, v_{k+1}, a_{k+1}] (h scalings and chain-rule factors
    folded in): q(t) = w_pos @ knots, qd(t) = w_vel @ knots, qdd(t) = w_acc @ knots. s and h broadcast.
    """
    return _weights(s, h, 0), _weights(s, h, 1), _weights(s, h, 2)


def bernstein_weights(h, derivative: int) -> np.ndarray:
    """(..., 6 - derivative, 6): the Bernstein (Bezier) coefficients of d^derivative q / dt^derivative
    on an interval of length h (any shape), as weights over its knot variables (as in
    `hermite_weights`). On the whole interval the derivative lies between its smallest and largest
    coefficient (the convex-hull property of a Bezier curve), and the first and last coefficients
    are its values at the interval's ends: bounding the coefficients bounds the curve between
    collocation points too, not only at them."""
    if derivative not in (0, 1, 2):
        raise ValueError(f"derivative: expected 0 (position), 1 (velocity) or 2 (acceleration), got {derivative!r}")
    h = np.asarray(h, dtype=float)
    degree = 5 - derivative
    powers = np.arange(derivative, 6)  # the monomials s^p that survive d^derivative / ds^derivative
    falling = np.array([np.prod(np.arange(p - derivative + 1, p + 1)) for p in powers], dtype=float)
    # Monomial coefficients in s (rows s^0 .. s^degree) over the knot variables, with h's scalings.
    monomial = falling[:, None] * _HERMITE.T[powers] * h[..., None, None] ** (_H_POWER - derivative)
    binomial = np.array([[comb(i, j) / comb(degree, j) if j <= i else 0.0 for j in range(degree + 1)] for i in range(degree + 1)])
    return binomial @ monomial


def hermite_jerk_weights(s, h) -> np.ndarray:
    """Jerk weights (..., 6), as in `hermite_weights`. The jerk is continuous inside intervals, not at knots."""
    return _weights(s, h, 3)


def _knot_times(knot_times, name: str = "knot_times") -> np.ndarray:
    """Validated read-only copy of the knot times (N,), N >= 2, finite and strictly increasing."""
    times = np.array(knot_times, dtype=float)
    if times.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D array of frame times, got shape {times.shape}")
    if times.size < 2:
        raise ValueError(f"{name}: need at least 2 frames, got {times.size}; pass the task's frame times t_0 < ... < t_(N-1)")
    if not np.all(np.isfinite(times)):
        raise ValueError(f"{name}: times must be finite; remove the NaN or inf entries")
    if not np.all(np.diff(times) > 0):
        raise ValueError(f"{name}: times must be strictly increasing; sort them and drop repeated frames")
    times.setflags(write=False)
    return times


class Stencil(NamedTuple):
    """Each collocation node as a linear combination of six knot variables (see the module docstring)."""

    index: np.ndarray  # (n_nodes, 6) int: knot-variable numbers 3k .. 3k + 5 of the node's interval k
    position: np.ndarray  # (n_nodes, 6): q(node) = position @ x[index]
    velocity: np.ndarray  # (n_nodes, 6): qd(node)
    acceleration: np.ndarray  # (n_nodes, 6): qdd(node)


@dataclass(frozen=True, eq=False)
class Collocation:
    """Nodes where constraints hold: every frame plus `points_per_interval` (m) interior points per interval.

    Interior points sit at s = j / (m + 1), j = 1..m. Nodes are ordered in time: interval k contributes
    its starting frame then its m interior points, and the last frame closes the list, so frame k is
    node k (m + 1) and there are (N - 1)(m + 1) + 1 nodes. A frame node uses the interval that starts at
    it (s = 0); the last frame uses the last interval with s = 1. With m = 0 the nodes are the frames.
    """

    knot_times: np.ndarray
    points_per_interval: int = 3

    def __post_init__(self):
        object.__setattr__(self, "knot_times", _knot_times(self.knot_times))
        m = self.points_per_interval
        if isinstance(m, bool) or not isinstance(m, int | np.integer) or not 0 <= m <= MAX_POINTS_PER_INTERVAL:
            raise ValueError(f"points_per_interval: expected an int in [0, {MAX_POINTS_PER_INTERVAL}], got {m!r}; 3 is the default")
        object.__setattr__(self, "points_per_interval", int(m))

    @classmethod
    def uniform(cls, frames: int, dt: float, points_per_interval: int = 3) -> "Collocation":
        """Frames at t_i = i dt, i = 0..frames-1."""
        if isinstance(frames, bool) or not isinstance(frames, int | np.integer) or frames < 2:
            raise ValueError(f"frames: expected an int >= 2, got {frames!r}; a curve needs at least two frames")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt: expected a positive finite time step, got {dt!r}; pass the frame spacing in seconds")
        return cls(np.arange(frames) * float(dt), points_per_interval)

    @property
    def frames(self) -> int:
        return self.knot_times.size

    @property
    def n_nodes(self) -> int:
        return (self.frames - 1) * (self.points_per_interval + 1) + 1

    @property
    def interval(self) -> np.ndarray:
        """(n_nodes,) int: the interval k whose curve piece the node evaluates."""
        per = self.points_per_interval + 1
        return np.append(np.repeat(np.arange(self.frames - 1), per), self.frames - 2)

    @property
    def s(self) -> np.ndarray:
        """(n_nodes,): the node's local coordinate in [0, 1] on its interval."""
        per = self.points_per_interval + 1
        return np.append(np.tile(np.arange(per) / per, self.frames - 1), 1.0)

    @property
    def times(self) -> np.ndarray:
        """(n_nodes,): node times; frame nodes are exactly the knot times."""
        k = self.interval
        times = self.knot_times[k] + self.s * (self.knot_times[k + 1] - self.knot_times[k])
        times[self.node_of_frame] = self.knot_times
        return times

    @property
    def is_frame(self) -> np.ndarray:
        """(n_nodes,) bool: the node is a frame (knot)."""
        return self.frame_of_node >= 0

    @property
    def frame_of_node(self) -> np.ndarray:
        """(n_nodes,) int: the frame a node is, or -1 for an interior point."""
        frame = np.full(self.n_nodes, -1)
        frame[self.node_of_frame] = np.arange(self.frames)
        return frame

    @property
    def node_of_frame(self) -> np.ndarray:
        """(frames,) int: the node of each frame, k (m + 1)."""
        return np.arange(self.frames) * (self.points_per_interval + 1)

    def stencil(self) -> Stencil:
        """Every node's knot-variable indices (q_j -> 3j, v_j -> 3j + 1, a_j -> 3j + 2) and weights."""
        k = self.interval
        index = 3 * k[:, None] + np.arange(6)
        position, velocity, acceleration = hermite_weights(self.s, self.knot_times[k + 1] - self.knot_times[k])
        return Stencil(index, position, velocity, acceleration)


def _coordinates(values, frames: int, name: str) -> np.ndarray:
    array = np.array(values, dtype=float)
    if array.ndim != 2 or array.shape[0] != frames:
        raise ValueError(f"{name}: expected shape (frames, coordinates) = ({frames}, n), got {array.shape}; reshape a single coordinate with .reshape(-1, 1)")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: values must be finite; remove the NaN or inf entries")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class QuinticTrajectory:
    """A C2 piecewise quintic Hermite motion: knot times (N,) and q, v, a at the knots, each (N, n)."""

    times: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray

    def __post_init__(self):
        times = _knot_times(self.times, "times")
        object.__setattr__(self, "times", times)
        for name in ("q", "v", "a"):
            object.__setattr__(self, name, _coordinates(getattr(self, name), times.size, name))
        if not self.q.shape == self.v.shape == self.a.shape:
            raise ValueError(f"q, v, a: expected one shape (frames, coordinates), got {self.q.shape}, {self.v.shape}, {self.a.shape}; give v and a the shape of q")

    @property
    def frames(self) -> int:
        return self.times.size

    @property
    def coordinates(self) -> int:
        return self.q.shape[1]

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def knot_vector(self) -> np.ndarray:
        """(3N, n): the knot variables stacked as q_j -> row 3j, v_j -> 3j + 1, a_j -> 3j + 2 (the stencil's numbering)."""
        return np.stack([self.q, self.v, self.a], axis=1).reshape(3 * self.frames, self.coordinates)

    @classmethod
    def from_knot_vector(cls, times, x) -> "QuinticTrajectory":
        """Inverse of `knot_vector`: x (3N, n) or (3N,) for a single coordinate."""
        times = _knot_times(times, "times")
        x = np.asarray(x, dtype=float)
        x = x.reshape(-1, 1) if x.ndim == 1 else x
        if x.ndim != 2 or x.shape[0] != 3 * times.size:
            raise ValueError(f"x: expected shape (3 * frames, coordinates) = ({3 * times.size}, n), got {x.shape}; stack q_j, v_j, a_j per knot")
        knots = x.reshape(times.size, 3, x.shape[1])
        return cls(times, knots[:, 0], knots[:, 1], knots[:, 2])

    def _locate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(interval, s, h) for each time; times within the tolerance of the ends are clipped onto them."""
        t = np.asarray(t, dtype=float)
        tolerance = _TIME_TOLERANCE * max(1.0, self.duration)
        if not np.all(np.isfinite(t)) or np.any(t < self.times[0] - tolerance) or np.any(t > self.times[-1] + tolerance):
            raise ValueError(f"t: times must lie in [{self.times[0]}, {self.times[-1]}] (the knot range); the curve does not extrapolate, so clip t or extend the knots")
        t = np.clip(t, self.times[0], self.times[-1])
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.frames - 2)
        h = self.times[k + 1] - self.times[k]
        return k, (t - self.times[k]) / h, h

    def _knots_of_interval(self, k: np.ndarray) -> np.ndarray:
        """(..., 6, n): [q_k, v_k, a_k, q_{k+1}, v_{k+1}, a_{k+1}] of each interval."""
        return np.stack([self.q[k], self.v[k], self.a[k], self.q[k + 1], self.v[k + 1], self.a[k + 1]], axis=-2)

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, qd, qdd), each t.shape + (n,), at times t in [t_0, t_{N-1}]; ValueError outside.

        A time exactly on a knot uses the interval starting there (the curve is C2, so either side agrees).
        """
        k, s, h = self._locate(t)
        knots = self._knots_of_interval(k)
        return tuple(np.einsum("...i,...ij->...j", w, knots) for w in hermite_weights(s, h))

    def jerk(self, t) -> np.ndarray:
        """Third derivative, t.shape + (n,), taken from the interval starting at t when t is a knot (it jumps there)."""
        k, s, h = self._locate(t)
        return np.einsum("...i,...ij->...j", hermite_jerk_weights(s, h), self._knots_of_interval(k))

    def sample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t, q, qd, qdd) on a uniform grid from t_0 to t_{N-1}, both included, spacing at most 1 / rate_hz."""
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz: expected a positive sampling rate, got {rate_hz!r}; e.g. 1000 for 1 kHz")
        steps = max(1, int(np.ceil(self.duration * rate_hz - 1e-9)))
        t = np.linspace(self.times[0], self.times[-1], steps + 1)
        return (t, *self.evaluate(t))

    @classmethod
    def from_positions(cls, times, q, cyclic: bool) -> "QuinticTrajectory":
        """Initial guess through knot positions q (N, n): v and a from a C2 cubic spline through them.

        Non-cyclic: 'not-a-knot' ends. Cyclic (last frame = first frame one period later): a periodic spline
        through q minus its linear drift (q_{N-1} - q_0) (t - t_0) / (t_{N-1} - t_0), the drift's slope added
        back to v; a joint (q_0 = q_{N-1}) has no drift, a travelling base keeps it, and v, a are equal at
        both ends. Two frames give a straight line. The cubic spline is exactly reproduced by the curve.
        """
        times = _knot_times(times, "times")
        q = _coordinates(q, times.size, "q")
        if times.size == 2:
            slope = (q[1] - q[0]) / (times[1] - times[0])
            return cls(times, q, np.tile(slope, (2, 1)), np.zeros_like(q))
        if cyclic:
            slope = (q[-1] - q[0]) / (times[-1] - times[0])
            periodic = q - slope * (times - times[0])[:, None]
            periodic[-1] = periodic[0]  # exact, as the periodic spline requires
            spline = CubicSpline(times, periodic, axis=0, bc_type="periodic")
            v, a = spline(times, 1) + slope, spline(times, 2)
            v[-1], a[-1] = v[0], a[0]
        else:
            spline = CubicSpline(times, q, axis=0, bc_type="not-a-knot")
            v, a = spline(times, 1), spline(times, 2)
        return cls(times, q, v, a)
