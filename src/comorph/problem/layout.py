"""The variable layout x = [design, q_1..q_N, tau_1..tau_N, f (stance contacts), kappa] as named blocks."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class VariableLayout:
    n_design: int
    frames: int
    nq: int
    na: int
    stance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))  # (frames, n_contacts)
    plan_scale: bool = False  # three plan-scale variables kappa at the end of x

    @property
    def n_contacts(self) -> int:
        return self.stance.shape[1] if self.stance.size else 0

    @property
    def n_contact_forces(self) -> int:
        return 3 * int(self.stance.sum())

    @property
    def design_index(self) -> np.ndarray:
        return np.arange(self.n_design)

    @property
    def q_index(self) -> np.ndarray:
        """(frames, nq) positions of every joint position in x."""
        return self.n_design + np.arange(self.frames * self.nq).reshape(self.frames, self.nq)

    @property
    def tau_index(self) -> np.ndarray:
        """(frames, na) positions of every actuator force in x."""
        start = self.n_design + self.frames * self.nq
        return start + np.arange(self.frames * self.na).reshape(self.frames, self.na)

    @property
    def contact_force_index(self) -> np.ndarray:
        """(frames, n_contacts, 3) positions of contact forces in x; -1 where the foot is in swing."""
        index = -np.ones((self.frames, self.n_contacts, 3), dtype=int)
        start = self.n_design + self.frames * (self.nq + self.na)
        index[self.stance] = start + np.arange(self.n_contact_forces).reshape(-1, 3)
        return index

    @property
    def plan_scale_index(self) -> np.ndarray:
        start = self.n_design + self.frames * (self.nq + self.na) + self.n_contact_forces
        return np.arange(start, start + 3) if self.plan_scale else np.zeros(0, dtype=int)

    @property
    def motion_index(self) -> np.ndarray:
        return np.arange(self.n_design, self.size)

    @property
    def size(self) -> int:
        return self.n_design + self.frames * (self.nq + self.na) + self.n_contact_forces + (3 if self.plan_scale else 0)

    def design(self, x: np.ndarray) -> np.ndarray:
        return x[: self.n_design]

    def q(self, x: np.ndarray) -> np.ndarray:
        return x[self.q_index]

    def tau(self, x: np.ndarray) -> np.ndarray:
        return x[self.tau_index]

    def contact_forces(self, x: np.ndarray) -> np.ndarray:
        """(frames, n_contacts, 3) contact forces in world, zero in swing."""
        index = self.contact_force_index
        return np.where(index >= 0, x[np.maximum(index, 0)], 0.0)

    def kappa(self, x: np.ndarray) -> np.ndarray:
        return x[self.plan_scale_index] if self.plan_scale else np.ones(3)

    def pack(self, design: np.ndarray, q: np.ndarray, tau: np.ndarray, contact_forces: np.ndarray | None = None, kappa: np.ndarray | None = None) -> np.ndarray:
        parts = [np.asarray(design, float).ravel(), np.asarray(q, float).ravel(), np.asarray(tau, float).ravel()]
        forces = np.zeros((self.frames, self.n_contacts, 3)) if contact_forces is None else np.asarray(contact_forces, float)
        parts.append(forces[self.stance].ravel())
        if self.plan_scale:
            parts.append(np.ones(3) if kappa is None else np.asarray(kappa, float))
        return np.concatenate(parts)
