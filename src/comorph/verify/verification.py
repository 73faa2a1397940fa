"""Does a point hold in physics? The dense check and the MuJoCo replay of one point, and of a run.

For a design-and-motion point x (`verify_point`):

1. the motion curve (`problem.motion_curve(x)`) is sampled densely (`VerifyOptions.rate_hz`, 1 kHz by
   default, plus every force node), and its dynamics recomputed by Pinocchio on the exported URDF
   (dense_dynamics): the dense actuator force profile, whose largest |value| is `dense_peak`, and
   for a floating base the balance error (the wrench the base lacks);
2. every limit is checked on those samples, between frames too (limits);
3. the motion is replayed open loop in MuJoCo (replay/simulate): its peak simulated force, the 99th
   percentile of it, the tracking error and whether it fell.

It holds when the dense peak is within `peak_tolerance` (5 %) of the predicted peak (the optimiser's,
`problem.peak_actuator_force(x)`), no limit is exceeded by more than its tolerance (1 mm, 1 mrad or
1 % of a force or speed bound), every joint is within its speed limit, the replay does not fall,
and the replay's peak is within 15 % of the predicted for a fixed-base arm, 30 % for a legged robot.

`verify_run` does this for a run's initial and final points (each task's, for a multi-task run) and
writes `verification.json` (README, "Verification") into the run directory.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from comorph.errors import ComorphError
from comorph.problem.problem import CoDesignProblem
from comorph.record.run_points import RunPoints, load_run_points, task_problems
from comorph.record.run_record import write_atomically
from comorph.replay.dense_dynamics import DYNAMICS_SOURCE, DenseDynamics, dense_dynamics
from comorph.replay.simulate import SimulationOptions, SimulationReport, simulate
from comorph.verify.limits import LimitCheck, Tolerances, check_limits, model_limit
from comorph.version import __version__

VERIFICATION_FILE = "verification.json"
NODE_TIME_TOLERANCE = 1e-9  # s: a grid sample this close to a force node is the node


@dataclass(frozen=True)
class VerifyOptions:
    """How densely to sample and what counts as holding (all thresholds in SI units or shares)."""

    rate_hz: float = 1000.0  # dense samples per second (the force nodes are added)
    peak_tolerance: float = 0.05  # the dense peak within this share of the predicted
    length_tolerance: float = 1e-3  # m a length limit may be exceeded by between frames
    angle_tolerance: float = 1e-3  # rad, the same for an angle limit
    relative_tolerance: float = 0.01  # share of a force or speed bound
    replay: bool = True  # run the MuJoCo replay (False: the dense check alone, the replay conditions not judged)
    replay_peak_tolerance_fixed: float = 0.15  # the replay's peak within this share of the predicted: fixed-base arm
    replay_peak_tolerance_legged: float = 0.30  # and for a legged robot (floating base or contacts)
    simulation: SimulationOptions = field(default_factory=SimulationOptions)

    def __post_init__(self):
        if not (isinstance(self.rate_hz, int | float) and math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ComorphError(f"rate_hz: {self.rate_hz!r} is not a positive sampling rate; give samples per second, e.g. 1000")
        for name in ("peak_tolerance", "replay_peak_tolerance_fixed", "replay_peak_tolerance_legged"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ComorphError(f"{name}: {value!r} is not a share >= 0; give e.g. 0.05 for 5 %")
        for name in ("length_tolerance", "angle_tolerance", "relative_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ComorphError(f"{name}: {value!r} must be positive; give e.g. 0.001")

    @property
    def tolerances(self) -> Tolerances:
        return Tolerances(self.length_tolerance, self.angle_tolerance, self.relative_tolerance)


@dataclass(frozen=True)
class PointVerification:
    """The verdict on one point, with the figures behind it (SI units; peaks in the peak actuator's unit)."""

    predicted_peak: float
    predicted_peak_actuator: str
    dense_peak: float  # inf when the dense forces are undefined somewhere (a four-bar that cannot close)
    dense_peak_actuator: str
    dense_peak_time: float
    dense_peak_per_actuator: dict[str, float]
    peak_unit: str
    fastest_joint_ratio: float | None  # largest |qd| / speed limit over the joints that have one (None: none has)
    fastest_joint: dict  # name, speed (rad/s), limit (rad/s or None), time (s): the joint nearest its limit, or the fastest
    limits: list[LimitCheck]
    balance_error: dict | None  # floating base: largest force (N) and moment (N m) the base lacks, and when
    actuation_residual_max: float  # N m the actuators cannot give at a joint (0 for a fully actuated robot)
    replay: SimulationReport | None
    replay_peak_tolerance: float
    checks: dict[str, bool]
    rate_hz: float
    samples: int
    dynamics: DenseDynamics = field(repr=False)

    @property
    def holds(self) -> bool:
        return all(self.checks.values())

    @property
    def worst_violation(self) -> LimitCheck | None:
        """The limit furthest past its tolerance (excess / tolerance), or None when none is."""
        violated = [check for check in self.limits if check.violated]
        return max(violated, key=lambda check: check.ratio) if violated else None

    @property
    def replay_peak(self) -> float | None:
        return None if self.replay is None else self.replay.peak_simulated

    @property
    def replay_peak_p99(self) -> float | None:
        return None if self.replay is None else self.replay.peak_simulated_p99

    @property
    def dense_peak_excess(self) -> float:
        """(dense - predicted) / predicted."""
        return (self.dense_peak - self.predicted_peak) / self.predicted_peak if self.predicted_peak > 0 else 0.0

    def as_dict(self) -> dict:
        """The JSON form of verification.json's points (stable keys first)."""
        replay = self.replay
        worst = self.worst_violation
        return _json_ready({
            "predicted_peak": self.predicted_peak,
            "dense_peak": self.dense_peak,
            "replay_peak": self.replay_peak,
            "replay_peak_p99": self.replay_peak_p99,
            "replay_fell": None if replay is None else bool(replay.fell),
            "tracking_error_max": None if replay is None else replay.end_effector_error_max,
            "fastest_joint_ratio": self.fastest_joint_ratio,
            "worst_violation": None if worst is None else worst.as_dict(),
            "holds": self.holds,
            "peak_unit": self.peak_unit,
            "predicted_peak_actuator": self.predicted_peak_actuator,
            "dense_peak_actuator": self.dense_peak_actuator,
            "dense_peak_time": self.dense_peak_time,
            "dense_peak_excess": self.dense_peak_excess,
            "dense_peak_per_actuator": self.dense_peak_per_actuator,
            "replay_fell_reason": None if replay is None else replay.fell_reason,
            "replay_peak_tolerance": self.replay_peak_tolerance,
            "joint_tracking_error_max": None if replay is None else replay.joint_error_max,
            "base_error_max": None if replay is None else replay.base_error_max,
            "base_tilt_max": None if replay is None else replay.base_tilt_max,
            "replay_mean_correlation": None if replay is None else replay.mean_correlation,
            "replay_timestep": None if replay is None else replay.timestep,
            "fastest_joint": self.fastest_joint,
            "balance_error": self.balance_error,
            "actuation_residual_max": self.actuation_residual_max,
            "limits": {check.name + (f" ({check.unit})" if _shared_name(self.limits, check) else ""): check.as_dict() for check in self.limits},
            "checks": self.checks,
            "rate_hz": self.rate_hz,
            "samples": self.samples,
        })


def _shared_name(checks: list[LimitCheck], check: LimitCheck) -> bool:
    """Two checks of one name (joint limits in rad and in m): their keys carry the unit."""
    return sum(c.name == check.name for c in checks) > 1


def _json_ready(value):
    """Plain JSON types, with non-finite floats as null (JSON has no inf or NaN)."""
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_ready(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


def sample_times(problem: CoDesignProblem, x: np.ndarray, rate_hz: float) -> np.ndarray:
    """A uniform grid at `rate_hz` over the plan, with every force node (frames included) added."""
    grid = problem.motion_curve(x).sample(rate_hz)[0]
    nodes = np.asarray(problem.node_times, dtype=float)
    near = np.abs(grid[:, None] - nodes[None, :]).min(axis=1) < NODE_TIME_TOLERANCE
    return np.union1d(grid[~near], nodes)


def is_legged(problem: CoDesignProblem) -> bool:
    return bool(problem.robot.floating or problem.plan.contacts)


def verify_point(problem: CoDesignProblem, x: np.ndarray, options: VerifyOptions = VerifyOptions()) -> PointVerification:
    """The dense check and the replay of one point of a single-task problem (module docstring)."""
    if not isinstance(problem, CoDesignProblem):
        raise ComorphError("verify_point takes one task's problem; verify a multi-task run with verify_run, or each of problem.task_problems")
    robot = problem.robot
    times = sample_times(problem, x, options.rate_hz)
    dynamics = dense_dynamics(problem, x, times)
    predicted = problem.peak(x)
    magnitude = np.abs(dynamics.actuator_force)
    undefined = ~np.isfinite(magnitude).all()
    n, k = np.unravel_index(np.argmax(np.where(np.isfinite(magnitude), magnitude, np.inf)), magnitude.shape)
    dense_peak = math.inf if undefined else float(magnitude[n, k])
    per_actuator = {name: float(np.max(magnitude[:, a])) if np.isfinite(magnitude[:, a]).all() else math.inf for a, name in enumerate(robot.actuator_names)}

    limits = check_limits(problem, x, dynamics, options.tolerances)
    fastest_ratio, fastest = _fastest_joint(robot, dynamics)
    balance = None
    if robot.floating:
        f, m = int(np.argmax(dynamics.base_force_residual)), int(np.argmax(dynamics.base_moment_residual))
        balance = {"force": float(dynamics.base_force_residual[f]), "force_time": float(times[f]), "moment": float(dynamics.base_moment_residual[m]), "moment_time": float(times[m])}

    replay = simulate(problem, x, options.simulation) if options.replay else None
    replay_tolerance = options.replay_peak_tolerance_legged if is_legged(problem) else options.replay_peak_tolerance_fixed
    scale = max(predicted.force, 1e-300)
    checks = {
        "dense_peak_within_tolerance": bool(abs(dense_peak - predicted.force) <= options.peak_tolerance * scale),
        "limits_hold_between_frames": not any(check.violated for check in limits),
        "joints_within_speed_limits": fastest_ratio is None or fastest_ratio <= 1.0 + options.relative_tolerance,
    }
    if replay is not None:
        checks["replay_did_not_fall"] = not replay.fell
        checks["replay_peak_within_tolerance"] = bool(abs(replay.peak_simulated - predicted.force) <= replay_tolerance * scale)
    return PointVerification(
        predicted_peak=predicted.force,
        predicted_peak_actuator=robot.actuator_names[predicted.actuator],
        dense_peak=dense_peak,
        dense_peak_actuator=robot.actuator_names[k],
        dense_peak_time=float(times[n]),
        dense_peak_per_actuator=per_actuator,
        peak_unit=robot.actuators[predicted.actuator].unit,
        fastest_joint_ratio=fastest_ratio,
        fastest_joint=fastest,
        limits=limits,
        balance_error=balance,
        actuation_residual_max=float(dynamics.actuation_residual.max(initial=0.0)),
        replay=replay,
        replay_peak_tolerance=replay_tolerance,
        checks=checks,
        rate_hz=float(options.rate_hz),
        samples=len(times),
        dynamics=dynamics,
    )


def _fastest_joint(robot, dynamics: DenseDynamics) -> tuple[float | None, dict]:
    """(largest |qd| / limit over joints with a speed limit or None, and that joint; without limits the fastest joint)."""
    joints = np.arange(robot.n_base, robot.nq)
    speed = np.abs(dynamics.qd[:, joints])
    limit = model_limit(robot, "joint_velocity_limit", robot.nq)[joints]
    limited = np.isfinite(limit)
    if speed.size == 0:
        return None, {"name": None, "speed": 0.0, "limit": None, "time": 0.0}
    if limited.any():
        ratio = np.where(limited, speed / np.where(limited, limit, 1.0), -np.inf)
        n, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        value = float(ratio[n, j])
    else:
        n, j = np.unravel_index(np.argmax(speed), speed.shape)
        value = None
    joint = {"name": robot.coordinate_names[joints[j]], "speed": float(speed[n, j]), "limit": float(limit[j]) if limited[j] else None, "time": float(dynamics.times[n])}
    return value, joint


# ---- a run ------------------------------------------------------------------------------------


UNITS = {
    "peaks": "N for a linear actuator, N m for a servo (peak_unit)",
    "times": "s",
    "tracking_error_max, base_error_max": "m",
    "joint_tracking_error_max, base_tilt_max": "rad",
    "speeds": "rad/s (joints), m/s or rad/s (actuators)",
    "balance_error": "force N, moment N m",
    "actuation_residual_max": "N m",
    "limits": "each in its own unit field",
}


def verify_run(run: str | Path | RunPoints, options: VerifyOptions = VerifyOptions()) -> dict:
    """Verify a run's initial and final points (each task's for a multi-task run), write
    RUN/verification.json atomically, and return what it holds (README, "Verification")."""
    points = run if isinstance(run, RunPoints) else load_run_points(run)
    tasks = task_problems(points.problem)
    verdicts = {name: {label: verify_point(task, x, options) for label, x in points.points.items()} for name, task in tasks.items()}
    record = verification_record(points.problem.robot.spec.name, verdicts, options)
    write_verification(points.directory, record)
    return record


def verification_record(spec_name: str, verdicts: dict[str, dict[str, PointVerification]], options: VerifyOptions) -> dict:
    """verification.json's content from each task's point verdicts (the single task named "")."""
    tasks = {name: {label: verdict.as_dict() for label, verdict in by_point.items()} for name, by_point in verdicts.items()}
    if list(tasks) == [""]:
        points = tasks[""]
    else:
        labels = next(iter(tasks.values())).keys()
        points = {label: combined_point({name: tasks[name][label] for name in tasks}) for label in labels}
    record = {
        "comorph_version": __version__,
        "spec_name": spec_name,
        "dynamics": DYNAMICS_SOURCE,
        "options": _json_ready(dataclasses.asdict(options)),
        "units": UNITS,
        "holds": all(point["holds"] for point in points.values()),
        "points": points,
    }
    if list(tasks) != [""]:
        record["tasks"] = {name: {"points": by_point} for name, by_point in tasks.items()}
    return record


def combined_point(by_task: dict[str, dict]) -> dict:
    """One point over all tasks of a multi-task run: the largest peaks and errors, the worst violation
    (named with its task), and holds only if it holds on every task."""

    def largest(key: str):
        values = [p[key] for p in by_task.values() if p[key] is not None]
        return max(values) if values else None

    violations = [dict(p["worst_violation"], task=name) for name, p in by_task.items() if p["worst_violation"] is not None]
    worst = max(violations, key=lambda v: math.inf if v["amount"] is None else v["amount"] / v["tolerance"]) if violations else None
    fell = [p["replay_fell"] for p in by_task.values()]
    peak_task = max(by_task, key=lambda name: by_task[name]["predicted_peak"])
    return {
        "predicted_peak": largest("predicted_peak"),
        "dense_peak": None if any(p["dense_peak"] is None for p in by_task.values()) else largest("dense_peak"),
        "replay_peak": largest("replay_peak"),
        "replay_peak_p99": largest("replay_peak_p99"),
        "replay_fell": None if None in fell else any(fell),
        "tracking_error_max": largest("tracking_error_max"),
        "fastest_joint_ratio": largest("fastest_joint_ratio"),
        "worst_violation": worst,
        "holds": all(p["holds"] for p in by_task.values()),
        "peak_unit": by_task[peak_task]["peak_unit"],
        "predicted_peak_task": peak_task,
        "tasks": list(by_task),
    }


def write_verification(directory: str | Path, record: dict) -> Path:
    path = Path(directory) / VERIFICATION_FILE
    write_atomically(path, json.dumps(record, indent=1, allow_nan=False))
    return path


def load_verification(directory: str | Path) -> dict | None:
    """A run's verification.json, or None when it has none (or an unreadable one)."""
    path = Path(directory) / VERIFICATION_FILE
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        return None


# ---- in words ---------------------------------------------------------------------------------


def format_amount(amount: float | None, unit: str) -> str:
    """An excess in readable units: mm for m, mrad for rad."""
    if amount is None:
        return "undefined"
    if unit == "m":
        return f"{1e3 * amount:.3g} mm"
    if unit == "rad":
        return f"{1e3 * amount:.3g} mrad"
    return f"{amount:.3g} {unit}".rstrip()


def describe_violation(violation: dict | None) -> str:
    if violation is None:
        return "none"
    task = f"{violation['task']}: " if violation.get("task") else ""
    return f"{task}{violation['name']}, {violation['element']} by {format_amount(violation['amount'], violation['unit'])} at t = {violation['time']:.3f} s"


def replay_outcome(point: dict) -> str:
    return "not replayed" if point["replay_fell"] is None else ("fell" if point["replay_fell"] else "did not fall")


def point_line(label: str, point: dict) -> str:
    """One line per point for the terminal: the three peaks, the worst violation, fell, holds."""
    unit = point["peak_unit"]

    def peak(value):
        return "n/a" if value is None else f"{value:.4g} {unit}"

    verdict = "holds" if point["holds"] else "does NOT hold"
    return (
        f"{label}: predicted peak {peak(point['predicted_peak'])}, dense {peak(point['dense_peak'])}, replay {peak(point['replay_peak'])}"
        f" (99th percentile {peak(point['replay_peak_p99'])}); worst violation: {describe_violation(point['worst_violation'])}; replay {replay_outcome(point)}; {verdict}"
    )


def record_lines(record: dict) -> list[str]:
    """point_line for every point, each task's too for a multi-task run."""
    lines = [point_line(label, point) for label, point in record["points"].items()]
    for name, task in (record.get("tasks") or {}).items():
        lines += [point_line(f"{label} ({name})", point) for label, point in task["points"].items()]
    return lines


def verification_warnings(record: dict) -> list[str]:
    """One sentence per problem found: a dense peak more than the tolerance above the predicted, or a
    limit exceeded between frames (each limit once per point)."""
    tolerance = record["options"]["peak_tolerance"]
    messages = []
    tasks = record.get("tasks") or {"": {"points": record["points"]}}
    for name, task in tasks.items():
        for label, point in task["points"].items():
            where = label + (f" ({name})" if name else "")
            dense, predicted, unit = point["dense_peak"], point["predicted_peak"], point["peak_unit"]
            if dense is None:
                messages.append(f"{where}: the dense actuator forces are undefined somewhere (a four-bar that cannot close)")
            elif predicted > 0 and dense > (1 + tolerance) * predicted:
                ratio = dense / predicted
                above = f"{ratio:.3g} times" if ratio >= 2 else f"{100 * (ratio - 1):.1f} % above"
                messages.append(f"{where}: the dense actuator peak {dense:.4g} {unit} ({point['dense_peak_actuator']} at t = {point['dense_peak_time']:.3f} s) is {above} the predicted {predicted:.4g} {unit}")
            for check in point["limits"].values():
                if check["violated"]:
                    messages.append(f"{where}: {check['name']} exceeded between frames: {check['element']} by {format_amount(check['amount'], check['unit'])} at t = {check['time']:.3f} s (tolerance {format_amount(check['tolerance'], check['unit'])})")
    return messages
