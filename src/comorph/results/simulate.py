"""Replay a planned motion in MuJoCo physics with the exported MJCF, open loop at the base.

The controller at every physics step, for the design and motion of one point x:

- reference: a cubic spline (not-a-knot) through the planned joint positions of the frames,
  differentiated for the reference velocity; the simulation starts on it at t = 0;
- feed-forward: the optimised actuator forces, interpolated linearly between frames, sent as
  the controls of the MJCF's motors (through the tendons of linear actuators);
- feedback: joint-space PD, tau_pd = Kp (q_ref - q) + Kd (qd_ref - qd), added directly as
  generalised forces through `qfrc_applied` (PD on joints does not map onto linear actuators one
  to one; applying it in joint space keeps the feedback the same for every design). The gains
  are the current mass matrix scaled, Kp = w^2 M(q), Kd = 2 zeta w M(q), so the error decays at
  about the rate w in every direction and pose. (Diagonal gains M_ii w^2 made the arm unstable,
  an outer joint's effective inertia 1 / (M^-1)_ii being up to 200 times below M_ii here; gains
  fixed at the first pose's M went unstable at w = 100 rad/s once the optimised arm had moved.)
  Each step runs mj_step1 (kinematics and M at the current state), sets the controls, then
  mj_step2, MuJoCo's pattern for a controller that reads the state.

The physics step is the largest step not above `max_timestep` that divides the frame interval,
so every frame falls on a step. The simulated actuator force is the feed-forward plus the PD
torque mapped to actuator space by least squares on the moment arms R(q) (minimum norm where R
has a null space); its Pearson correlation with the predicted (interpolated) profile is reported
per actuator, as the paper's hardware test reported 0.7 for its measured torques.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from rich.table import Table
from scipy.interpolate import CubicSpline

from comorph.plan.inverse_kinematics import target_vector
from comorph.problem.problem import CoDesignProblem
from comorph.results.mjcf_export import actuator_indices, dof_indices, end_effector_site, mjcf_text

JOINT_RANGE_TOLERANCE = 1e-3  # rad: MuJoCo's soft joint limits let a joint sink this far past its range


@dataclass(frozen=True)
class SimulationOptions:
    max_timestep: float = 0.001  # s
    natural_frequency: float = 50.0  # rad/s: the PD loop's error decay rate, in every direction
    damping_ratio: float = 1.0
    feed_forward: bool = True  # send the optimised forces; False: PD alone
    fall_threshold: float = 0.3  # rad: a joint tracking error above this counts as a fall


@dataclass(frozen=True)
class SimulationTrace:
    """Everything recorded at every physics step, in robot joint and actuator order; it ends
    early if the physics became unstable."""

    times: np.ndarray  # (steps + 1,)
    q: np.ndarray  # (steps + 1, nq) simulated
    q_reference: np.ndarray  # (steps + 1, nq)
    simulated_force: np.ndarray  # (steps + 1, na) feed-forward + PD mapped to actuators
    predicted_force: np.ndarray  # (steps + 1, na) the optimised profile, interpolated
    end_effector: np.ndarray  # (frames, 3 * n_end_effectors) simulated at the frame times (NaN if not reached)
    actuator_lengths: np.ndarray  # (steps + 1, n linear) simulated


@dataclass(frozen=True)
class SimulationReport:
    timestep: float
    joint_error_rms: float  # rad, over all steps and joints
    joint_error_max: float  # rad
    end_effector_error_rms: float  # m, distance to the targets at the frame times
    end_effector_error_max: float  # m
    fell: bool
    fell_reason: str  # "" when it did not fall
    stroke_violation_max: float  # m by which a linear actuator left [body, body + stroke]
    peak_simulated_force: dict[str, float]  # N or N·m per actuator
    peak_predicted_force: dict[str, float]
    correlation: dict[str, float]  # Pearson, simulated vs predicted, per actuator
    trace: SimulationTrace

    @property
    def mean_correlation(self) -> float:
        values = [v for v in self.correlation.values() if np.isfinite(v)]
        return float(np.mean(values)) if values else float("nan")


def pd_gains(mass_matrix: np.ndarray, options: SimulationOptions) -> tuple[np.ndarray, np.ndarray]:
    """(Kp, Kd), symmetric positive definite like M, so the PD loop is stable for any design."""
    w = options.natural_frequency
    return w**2 * mass_matrix, 2.0 * options.damping_ratio * w * mass_matrix


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation; NaN when either profile is constant (it is then undefined)."""
    a, b = a - a.mean(), b - b.mean()
    norm = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b / norm) if norm > 1e-12 * max(1.0, len(a)) else float("nan")


def simulate(problem: CoDesignProblem, x: np.ndarray, options: SimulationOptions = SimulationOptions()) -> SimulationReport:
    """Replay x's motion on x's design in MuJoCo and measure how well it is tracked."""
    robot, plan, layout = problem.robot, problem.plan, problem.layout
    design = layout.design(x)
    substeps = math.ceil(plan.dt / options.max_timestep - 1e-9)
    timestep = plan.dt / substeps
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, design, timestep))
    data = mujoco.MjData(model)
    dof, act = dof_indices(model, robot), actuator_indices(model, robot)
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, end_effector_site(n)) for n in robot.end_effector_names]

    steps = substeps * (plan.frames - 1)
    times = np.arange(steps + 1) * timestep
    spline = CubicSpline(plan.times, layout.q(x), axis=0)
    q_reference, qd_reference = spline(times), spline(times, 1)
    tau = layout.tau(x)
    predicted = np.column_stack([np.interp(times, plan.times, tau[:, k]) for k in range(robot.na)])
    feed_forward = predicted if options.feed_forward else np.zeros_like(predicted)

    data.qpos[dof], data.qvel[dof] = q_reference[0], qd_reference[0]
    mass_matrix = np.zeros((model.nv, model.nv))

    q = np.empty((steps + 1, robot.nq))
    pd_torque = np.empty((steps + 1, robot.nv))
    end_effector = np.full((plan.frames, 3 * len(sites)), np.nan)
    unstable_at = None
    for n in range(steps + 1):
        mujoco.mj_step1(model, data)  # positions, velocities, M at the current state
        q[n] = data.qpos[dof]
        mujoco.mj_fullM(model, data, mass_matrix)
        kp, kd = pd_gains(mass_matrix[np.ix_(dof, dof)], options)
        pd_torque[n] = kp @ (q_reference[n] - q[n]) + kd @ (qd_reference[n] - data.qvel[dof])
        if n % substeps == 0:  # a frame time
            end_effector[n // substeps] = np.concatenate([data.site_xpos[s] for s in sites]) if sites else []
        if n == steps:
            break
        data.qfrc_applied[dof] = pd_torque[n]
        data.ctrl[act] = feed_forward[n]
        mujoco.mj_step2(model, data)
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:  # MuJoCo reset the state: stop here
            unstable_at = n
            break
    done = (steps if unstable_at is None else unstable_at) + 1  # steps recorded

    q, pd_torque = q[:done], pd_torque[:done]
    moment_arms = robot.moment_arms.map(done)(q.T, design).full().reshape(robot.nv, done, robot.na)
    simulated = feed_forward[:done].copy()
    for n in range(done):
        simulated[n] += np.linalg.lstsq(moment_arms[:, n, :], pd_torque[n], rcond=None)[0]
    lengths = robot.actuator_lengths.map(done)(q.T, design).full().T
    trace = SimulationTrace(times[:done], q, q_reference[:done], simulated, predicted[:done], end_effector, lengths)
    return _report(problem, options, timestep, trace, layout.kappa(x), unstable=unstable_at is not None)


def _report(problem: CoDesignProblem, options: SimulationOptions, timestep: float, trace: SimulationTrace, kappa: np.ndarray, unstable: bool) -> SimulationReport:
    robot = problem.robot
    joint_error = np.abs(trace.q - trace.q_reference)
    targets = target_vector(robot, problem.plan) * np.tile(kappa, len(robot.end_effector_names))  # the plan as scaled
    reached = ~np.isnan(trace.end_effector[:, 0]) if trace.end_effector.size else np.zeros(0, bool)  # frames simulated
    distances = np.linalg.norm((trace.end_effector - targets)[reached].reshape(int(reached.sum()), -1, 3), axis=2)
    below = trace.q < robot.joint_lower - JOINT_RANGE_TOLERANCE
    above = trace.q > robot.joint_upper + JOINT_RANGE_TOLERANCE
    reason = ""
    if unstable:
        reason = f"the simulation became unstable at t = {trace.times[-1]:.3f} s"
    elif below.any() or above.any():
        step, joint = np.argwhere(below | above)[0]
        reason = f"{robot.joint_names[joint]} left its range at t = {trace.times[step]:.3f} s"
    elif joint_error.max() > options.fall_threshold:
        step, joint = np.unravel_index(np.argmax(joint_error > options.fall_threshold), joint_error.shape)
        reason = f"{robot.joint_names[joint]} fell {options.fall_threshold} rad behind at t = {trace.times[step]:.3f} s"
    linear = [robot.actuators[k] for k in robot.linear_actuator_indices]
    lower = np.array([a.length_lower for a in linear])
    upper = np.array([a.length_upper for a in linear])
    stroke = np.maximum(lower - trace.actuator_lengths, trace.actuator_lengths - upper).max(initial=0.0)
    names = robot.actuator_names
    return SimulationReport(
        timestep=timestep,
        joint_error_rms=float(np.sqrt(np.mean(joint_error**2))),
        joint_error_max=float(joint_error.max()),
        end_effector_error_rms=float(np.sqrt(np.mean(distances**2))) if distances.size else 0.0,
        end_effector_error_max=float(distances.max(initial=0.0)),
        fell=bool(reason),
        fell_reason=reason,
        stroke_violation_max=float(max(stroke, 0.0)),
        peak_simulated_force={n: float(np.abs(trace.simulated_force[:, k]).max()) for k, n in enumerate(names)},
        peak_predicted_force={n: float(np.abs(trace.predicted_force[:, k]).max()) for k, n in enumerate(names)},
        correlation={n: pearson(trace.simulated_force[:, k], trace.predicted_force[:, k]) for k, n in enumerate(names)},
        trace=trace,
    )


def simulation_table(name: str, reports: dict[str, SimulationReport], options: SimulationOptions) -> Table:
    """One column per replayed point ("initial", "final"): tracking, falls, peaks and correlation."""
    feed = "optimised forces as feed-forward" if options.feed_forward else "no feed-forward"
    table = Table(title=f"{name}: MuJoCo replay, PD at {options.natural_frequency:g} rad/s + {feed}")
    table.add_column("", style="bold")
    for label in reports:
        table.add_column(label, justify="right")
    columns = list(reports.values())

    def row(title: str, cell) -> None:
        table.add_row(title, *[cell(r) for r in columns])

    row("physics step (ms)", lambda r: f"{1e3 * r.timestep:.4g}")
    row("joint error RMS / max (mrad)", lambda r: f"{1e3 * r.joint_error_rms:.3g} / {1e3 * r.joint_error_max:.3g}")
    row("end-effector error at frames RMS / max (mm)", lambda r: f"{1e3 * r.end_effector_error_rms:.3g} / {1e3 * r.end_effector_error_max:.3g}")
    row("fell", lambda r: f"yes: {r.fell_reason}" if r.fell else "no")
    row("stroke exceeded by (mm)", lambda r: f"{1e3 * r.stroke_violation_max:.3g}")
    table.add_section()
    for actuator in columns[0].peak_simulated_force:
        row(f"{actuator} peak simulated / predicted", lambda r, a=actuator: f"{r.peak_simulated_force[a]:.1f} / {r.peak_predicted_force[a]:.1f}")
    table.add_section()
    for actuator in columns[0].correlation:
        row(f"{actuator} Pearson r", lambda r, a=actuator: f"{r.correlation[a]:.3f}")
    row("mean Pearson r", lambda r: f"{r.mean_correlation:.3f}")
    return table
