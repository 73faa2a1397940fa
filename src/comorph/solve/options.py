"""The options, records and result of a run of Algorithm 1: plain values that the driver, the
strategies, the run record and the command line share."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from comorph.solve.edit_step import QPSolver, StepWeights
from comorph.spec import ObjectiveKind, ObjectiveSpec


class ForceStrategy(str, Enum):
    PAPER = "paper"  # pin the single peak force and ask for `rate` less (the paper's rule)
    MINIMAX = "minimax"  # bring every force near the peak down at once (solve/minimax.py)


class EditMode(str, Enum):
    FORCE = "force"  # lower the peak actuator force, design and motion free
    MOTION = "motion"  # lower the peak actuator force, design pinned
    PARAMETER = "param"  # change one design parameter by a fixed amount


class StopReason(str, Enum):
    """Why a run stopped, in words for the robot's designer (result.json's `stop_reason`)."""

    ITERATION_LIMIT = "reached the iteration limit"
    ERROR_THRESHOLD = "no step, however small, kept the motion physically valid"  # the paper's stop rule, after halving
    UNREACHABLE = "the robot's limits allow no further change"
    STALLED = "the steps became too small to go on"  # a descent that no longer lowers the peak, or a change the limits all but block
    SOLVER_FAILED = "the step could not be computed (a numerical failure of the QP solvers, not a limit of the robot)"
    EDITED = "saved from the interactive editor (comorph edit)"


def effort_number(value: float, unit: str) -> str:
    """An actuator's force or torque as text, with the digits that fit it: a linear actuator's N to
    0.1 N (whole newtons from 1 kN up), a servo's N m to three significant digits."""
    if not math.isfinite(value):
        return str(value)
    if unit == "N m":
        if value == 0.0:
            return "0"
        rounded = float(f"{value:.3g}")  # 0.9996 rounds to 1.00, not 1.000
        return f"{rounded:.{max(0, 2 - math.floor(math.log10(abs(rounded))))}f}"
    return f"{value:.1f}" if abs(value) < 1000.0 else f"{value:.0f}"


def effort_text(value: float, unit: str) -> str:
    """effort_number with its unit: "104.3 N", "0.163 N m"."""
    return f"{effort_number(value, unit)} {unit}"


@dataclass(frozen=True)
class ObjectiveOptions:
    """What force and motion modes lower (the spec's `objective`, solve/objective_step.py): `kind`,
    the weights of a weighted sum (each term divided by its value at the run's start,
    `normalizers`, filled in when the run starts so that a resumed run divides by the same), and
    upper bounds (SI units) that every accepted point keeps."""

    kind: ObjectiveKind = ObjectiveKind.PEAK
    weights: dict[str, float] = field(default_factory=dict)
    bounds: dict[str, float] = field(default_factory=dict)
    normalizers: dict[str, float] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "kind", ObjectiveKind(self.kind))  # from result.json: a plain string

    def __hash__(self) -> int:  # options stay hashable, as they were before objectives (dict fields)
        return hash((self.kind, *(tuple(sorted(d.items())) for d in (self.weights, self.bounds, self.normalizers))))

    @classmethod
    def from_spec(cls, spec: ObjectiveSpec) -> ObjectiveOptions:
        return cls(spec.kind, dict(spec.weights or {}), dict(spec.bounds))

    @property
    def terms(self) -> list[str]:
        """The measures the objective is made of (a weighted sum's terms of non-zero weight)."""
        if self.kind is ObjectiveKind.WEIGHTED:
            return [term for term, weight in self.weights.items() if weight > 0]
        return [self.kind.value]

    @property
    def is_plain_peak(self) -> bool:
        """The paper's objective alone: lowered by the peak strategies (minimax or the paper's rule)."""
        return self.kind is ObjectiveKind.PEAK and not self.bounds


@dataclass(frozen=True)
class OptimizeOptions:
    mode: EditMode = EditMode.FORCE
    iterations: int = 1000
    parameter: str | None = None  # PARAMETER mode: which design parameter
    delta: float | None = None  # PARAMETER mode: change per iteration (SI units)
    rate: float = 0.01  # FORCE and MOTION modes: share of the peak force removed per iteration
    error_threshold: float = 1e-6  # E above this after retraction rejects a step (paper: 1e-6)
    inequality_tolerance: float = 1e-9  # m or rad; an accepted point violates no inequality by more
    min_fraction: float = 1.0 / 64  # smaller shares of the requested change count as stalled
    weights: StepWeights = StepWeights()
    solver: QPSolver = QPSolver.ACTIVE_SET
    strategy: ForceStrategy = ForceStrategy.MINIMAX  # force and motion modes: how the peak is lowered (minimax won on every example, benchmarks/RESULTS.md)
    objective: ObjectiveOptions | None = None  # force and motion modes: what is lowered; None: the spec's `objective`


@dataclass
class IterationRecord:
    iteration: int
    request: str
    fraction: float  # share of the requested change that was made
    status: str  # "full" or "partial"
    message: str
    peak_actuator_force: float
    peak_actuator: str
    peak_frame: int
    constraint_error: float
    inequality_violation: float
    design: dict[str, float]
    timings: dict[str, float] = field(default_factory=dict)
    objectives: dict[str, float] = field(default_factory=dict)  # peak, rms, work and mass at the accepted point
    # The accepted step's design-weight multiplier and the share of the request it was solved for
    # (optimize starts the next iteration from them; a resumed run reads them back).
    design_stiffness: float = 1.0
    scale: float = 1.0


@dataclass
class OptimizeResult:
    x_initial: np.ndarray
    x: np.ndarray  # the last accepted point
    history: list[IterationRecord]
    stop_reason: StopReason
    message: str
