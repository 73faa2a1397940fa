"""Gait generators: base and foot trajectories with the contact schedule, for one gait cycle.

Frame k is at phase t = k / (frames - 1) of the cycle; the last frame is the first one a
period later (a cyclic plan): the base has moved one step length forward and every foot has
swung once, so the joint positions repeat. A foot is in swing at the frames strictly inside
its swing window; lift-off and touch-down frames are stance frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from comorph.spec import GaitSpec

PHASE_TOLERANCE = 1e-6  # a frame this close to a swing's edge is its lift-off or touch-down (a stance frame)


@dataclass(frozen=True)
class GeneratedPlan:
    targets: dict[str, np.ndarray]  # foot -> (frames, 3)
    contacts: dict[str, np.ndarray]  # foot -> (frames,) True in stance
    base_position: np.ndarray  # (frames, 3)
    base_orientation: np.ndarray  # (frames, 3) yaw, pitch, roll


def swing_windows(gait: GaitSpec) -> dict[str, tuple[float, float]]:
    """(start phase, duration) of each foot's swing. Each foot (walk) or diagonal pair (trot) has
    an equal slot of the cycle: it swings for the first 1 - four_foot_support of its slot, and
    every foot is on the ground for the rest."""
    feet = list(gait.order or gait.footholds)
    swinging = 1.0 - gait.four_foot_support
    if gait.type == "walk":  # one foot in swing at a time, in the given order
        return {foot: (k / len(feet), swinging / len(feet)) for k, foot in enumerate(feet)}
    # trot: diagonal pairs swing together, half a cycle each; a foot pairs with its diagonal
    first = feet[0]
    fx, fy = gait.footholds[first]
    diagonal = min((f for f in feet if f != first), key=lambda f: np.hypot(gait.footholds[f][0] + fx, gait.footholds[f][1] + fy))
    return {foot: ((0.0 if foot in (first, diagonal) else 0.5), swinging / 2) for foot in feet}


def gait_plan(gait: GaitSpec, frames: int) -> GeneratedPlan:
    phase = np.linspace(0.0, 1.0, frames)
    L = gait.step_length
    base = np.column_stack([L * phase, np.zeros(frames), np.full(frames, gait.base_height)])
    windows = swing_windows(gait)
    if gait.type == "walk" and gait.sway:
        # Sway toward the side that stays on the ground: away from the swinging feet's side.
        sides = {foot: np.sign(gait.footholds[foot][1]) for foot in windows}
        first_side = sides[next(iter(windows))]
        base[:, 1] = -first_side * gait.sway * np.sin(2 * np.pi * phase)
    targets, contacts = {}, {}
    for foot, (start, duration) in windows.items():
        x_nominal, y_nominal = gait.footholds[foot]
        middle = start + duration / 2
        before, after = x_nominal + L * middle - L / 2, x_nominal + L * middle + L / 2
        s = np.clip((phase - start) / duration, 0.0, 1.0)
        swinging = (phase > start + PHASE_TOLERANCE) & (phase < start + duration - PHASE_TOLERANCE)
        x = np.where(phase <= start, before, np.where(phase >= start + duration, after, before + (after - before) * (1 - np.cos(np.pi * s)) / 2))
        z = np.where(swinging, gait.swing_height * np.sin(np.pi * s), 0.0)
        targets[foot] = np.column_stack([x, np.full(frames, y_nominal), z])
        contacts[foot] = ~swinging
    return GeneratedPlan(targets, contacts, base, np.zeros((frames, 3)))
