"""The rolling gait of a tetrahedral robot (Ha et al. 2018, section 5.5, after Pai et al. 1995).

The four feet are the vertices of a regular tetrahedron of side `edge_length` standing on one
face: the edge feet at (+-edge/2, 0, 0), the back foot behind them and the top foot above the
face's centre. The tetrahedron rolls over its edge on the world x axis toward +y: turning it
about that edge by the supplement of its dihedral angle, pi - arccos(1/3) (109.47 deg), puts the
top vertex on the ground beyond the edge, where the back vertex mirrors, and the back vertex on
top. Choosing the edge along x keeps the body's turn a pure roll, away from the Z-Y-X pitch
singularity.

Over the cycle (phase t = k / (frames - 1)):
- the edge feet stay put;
- the top foot follows its vertex's arc about the edge down to the ground for t <= landing and
  stands from then on; the back foot stands until t >= lift and then follows its vertex's arc up
  to the top; landing = (1 - f) / 2 and lift = (1 + f) / 2 for a four-foot share f, so in between
  all four feet are down and the body can cross the edge;
- the body turns with the tetrahedron about the world x axis, R = Rx(-a) R0 with a eased from 0
  to the full roll, and moves at base_height from above the first support triangle's centre to
  above the second's; comorph.plan.balance then shifts it horizontally so the centre of mass stays
  inside the support polygon.
With R0 = Rx(54.7356 deg) for a body whose legs point at (+-1, 0, -1/sqrt 2) and (0, +-1, 1/sqrt 2)
(top leg up), the last pose is the first one mirrored in the vertical plane through the edge.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from comorph.model.spatial import rotation_rpy, rpy_rotation
from comorph.plan.gaits import GeneratedPlan
from comorph.spec import RollGaitSpec

ROLL_ANGLE = np.pi - np.arccos(1.0 / 3.0)  # supplement of the regular tetrahedron's dihedral angle
# The mirror in the vertical plane through the edge (y -> -y) maps the first pose to the last.
MIRROR = np.diag([1.0, -1.0])
TURN_WITH_FOUR_FEET = 0.2  # share of the body's turn made while all four feet are down
TRAVEL_WITH_FOUR_FEET = 0.2  # share of its travel across the edge made then


def rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rolled(point: np.ndarray, angle: float) -> np.ndarray:
    """A point of the tetrahedron after it rolled by `angle` over the edge on the x axis (toward +y)."""
    return rotation_x(-angle) @ point


def tetrahedron(edge: float) -> dict[str, np.ndarray]:
    """The four vertices at the start: edge feet at +x and -x, back foot, top foot."""
    inradius = edge / (2 * np.sqrt(3))  # of the ground triangle
    return {
        "edge_plus": np.array([edge / 2, 0.0, 0.0]),
        "edge_minus": np.array([-edge / 2, 0.0, 0.0]),
        "back": np.array([0.0, -3 * inradius, 0.0]),
        "top": np.array([0.0, -inradius, edge * np.sqrt(2.0 / 3.0)]),
    }


def _ease(u: np.ndarray) -> np.ndarray:
    """0 -> 1 with zero slope at both ends."""
    return (1 - np.cos(np.pi * np.clip(u, 0.0, 1.0))) / 2


def _staged(phase: np.ndarray, landing: float, lift: float, middle: float) -> np.ndarray:
    """0 -> 1 over the cycle, `middle` of it while all four feet are down (landing to lift) and
    the rest split between the two swings: a smooth monotone curve through those stages."""
    if lift - landing < 1e-9:
        return _ease(phase)
    knots = PchipInterpolator([0.0, landing, lift, 1.0], [0.0, (1 - middle) / 2, (1 + middle) / 2, 1.0])
    return knots(phase)


def roll_phases(gait: RollGaitSpec) -> tuple[float, float]:
    """(landing, lift): the phase the top foot lands at and the back foot lifts at."""
    return (1 - gait.four_foot_support) / 2, (1 + gait.four_foot_support) / 2


def roll_plan(gait: RollGaitSpec, frames: int) -> GeneratedPlan:
    phase = np.linspace(0.0, 1.0, frames)
    landing, lift = roll_phases(gait)
    vertices = tetrahedron(gait.edge_length)
    plus, minus, back, top = gait.feet
    top_share = _ease(phase / landing)  # of the top vertex's arc done at each frame
    back_share = _ease((phase - lift) / (1 - lift))
    targets = {
        plus: np.tile(vertices["edge_plus"], (frames, 1)),
        minus: np.tile(vertices["edge_minus"], (frames, 1)),
        back: np.array([rolled(vertices["back"], ROLL_ANGLE * s) for s in back_share]),
        top: np.array([rolled(vertices["top"], ROLL_ANGLE * s) for s in top_share]),
    }
    # A tolerance so a frame exactly at the landing or lift phase counts as a stance frame.
    contacts = {plus: np.ones(frames, bool), minus: np.ones(frames, bool), back: phase <= lift + 1e-6, top: phase >= landing - 1e-6}
    inradius = gait.edge_length / (2 * np.sqrt(3))
    # The body turns mostly while a foot swings and crosses the edge mostly with four feet down.
    turn, travel = _staged(phase, landing, lift, TURN_WITH_FOUR_FEET), _staged(phase, landing, lift, TRAVEL_WITH_FOUR_FEET)
    base_position = np.column_stack([np.zeros(frames), inradius * (2 * travel - 1), np.full(frames, gait.base_height)])
    start = rpy_rotation(gait.base_rpy_deg)
    rpy = np.unwrap(np.array([rotation_rpy(rotation_x(-ROLL_ANGLE * s) @ start) for s in turn]), axis=0)
    return GeneratedPlan(targets, contacts, base_position, rpy[:, ::-1].copy())
