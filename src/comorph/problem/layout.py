"""The variable layout x = [design, q_1..q_N, tau_1..tau_N] as named blocks with index sets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class VariableLayout:
    n_design: int
    frames: int
    nq: int
    na: int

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
    def motion_index(self) -> np.ndarray:
        return np.arange(self.n_design, self.size)

    @property
    def size(self) -> int:
        return self.n_design + self.frames * (self.nq + self.na)

    def design(self, x: np.ndarray) -> np.ndarray:
        return x[: self.n_design]

    def q(self, x: np.ndarray) -> np.ndarray:
        return x[self.q_index]

    def tau(self, x: np.ndarray) -> np.ndarray:
        return x[self.tau_index]

    def pack(self, design: np.ndarray, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(design, float).ravel(), np.asarray(q, float).ravel(), np.asarray(tau, float).ravel()])
