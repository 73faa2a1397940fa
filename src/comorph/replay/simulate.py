"""Replay a planned motion in MuJoCo physics with the exported MJCF, open loop, no balance controller.

The controller at every physics step, for the design and motion of one point x:

- reference: the motion curve of x, q(t) and qd(t) from `problem.motion_curve(x)`, the one curve
  the optimiser, the exports and the dense check read (replay_reference); the simulation starts on
  it at t = 0: a floating base at its planned pose and velocity, every four-bar closed
  (mujoco_state);
- feed-forward: the actuator forces the curve needs, its inverse dynamics with the planned contact
  forces (replay_reference.reference_forces: the optimised forces at the force nodes, the dynamics
  between them rather than the planned forces' straight lines), sent as the controls of the MJCF's
  motors (on the tendon of a linear actuator, on the crank hinge of a four-bar, so the servo torque
  reaches the joint through the simulated linkage);
- feedback: a PD servo on every joint, tau_pd = Kp (q_ref - q) + Kd (qd_ref - qd), with constant
  gains like a real servo's, acting on the joint directly (PD on joints does not map onto linear
  actuators or linkages one to one; in joint space the feedback is the same for every design).
  Kp = w^2 I and Kd = 2 zeta w I per joint, where I is the joint's inertia at the first frame: the
  diagonal of the joint block of the mass matrix, and for a floating base the inertia with the
  stance feet held on the ground (the base following the joints), so a stance leg's servo is
  scaled to the body it carries, not to its own light links. Scaled to the free leg alone (the
  joint block of M), a rear ankle's servo had 0.5 N·m/rad against about 1 N·m/rad of the body's
  weight, and the quadruped buckled while standing still. The servo is MuJoCo's joint spring
  (stiffness Kp, its reference moved to q_ref every step) and joint damping Kd, with Kd qd_ref as
  an applied force, integrated with MuJoCo's implicitfast integrator, which treats the damping
  implicitly: explicit PD forces went unstable on the light legs at 1 ms steps. MuJoCo's
  velocities are those of the half steps (see simulate), and the servo's velocity reference is
  read there too. Each step runs
  mj_step1 (kinematics at the current state), records, then mj_step2.
- nothing acts on a floating base: it moves only through the feet's contacts with the ground (foot
  spheres on a plane with the task's friction coefficient), as in the paper's hardware test, which
  replayed the plan without any balance controller.

The physics step is the largest step not above `max_timestep` that divides the frame interval,
so every frame falls on a step. The simulated actuator force is the feed-forward plus the PD
torque mapped to actuator space by least squares on the moment arms R(q) (minimum norm where R
has a null space); its Pearson correlation with the predicted (feed-forward) profile is reported
per actuator, as the paper's hardware test reported 0.7 for its measured currents. It is high
partly by construction, since the feed-forward is part of both.

A fall: MuJoCo going unstable, a joint leaving its range, and then for a fixed base a joint falling
`fall_threshold` behind its reference; for a floating base the base dropping below
`fall_height_fraction` of its planned height above the ground, or tilting `fall_tilt_deg` away
from its planned orientation.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from rich.table import Table

from comorph.export.mjcf_export import (
    actuator_indices,
    contacts_of,
    end_effector_site,
    mjcf_text,
)
from comorph.export.mujoco_state import MujocoCoordinates, base_rotation, wrap_near
from comorph.plan.inverse_kinematics import target_vector
from comorph.problem.problem import CoDesignProblem
from comorph.record.run_points import RunPoints, load_run_points, task_problems
from comorph.record.run_record import write_atomically
from comorph.replay.replay_reference import reference_forces, reference_motion, velocity_reference

JOINT_RANGE_TOLERANCE = 1e-3  # rad: MuJoCo's soft joint limits let a joint sink this far past its range
# Default physics steps. With contacts the stiff servos of light swing legs need a finer step: on the
# optimised servo quadruped the mean Pearson r was 0.07 / 0.46 / 0.48 / 0.41 at 1 / 0.25 / 0.1 / 0.05 ms
# (the initial design's 0.74 / 0.82 / 0.82 / 0.81).
FREE_TIMESTEP = 1e-3  # s, robots without contacts
CONTACT_TIMESTEP = 1e-4  # s, robots with contacts


@dataclass(frozen=True)
class SimulationOptions:
    max_timestep: float | None = None  # s; None: FREE_TIMESTEP, or CONTACT_TIMESTEP with contacts
    natural_frequency: float = 50.0  # rad/s: the PD loop's error decay rate, in every direction
    damping_ratio: float = 1.0
    feed_forward: bool = True  # send the optimised forces; False: PD alone
    fall_threshold: float = 0.3  # rad: fixed base, a joint tracking error above this counts as a fall
    fall_height_fraction: float = 0.5  # floating base: below this share of the planned base height is a fall
    fall_tilt_deg: float = 30.0  # floating base: tilted this far from the planned orientation is a fall


@dataclass(frozen=True)
class SimulationTrace:
    """Everything recorded at every physics step, in comorph's coordinates (base first) and
    actuator order; it ends early if the physics became unstable."""

    times: np.ndarray  # (steps + 1,)
    q: np.ndarray  # (steps + 1, nq) simulated
    q_reference: np.ndarray  # (steps + 1, nq)
    simulated_force: np.ndarray  # (steps + 1, na) feed-forward + PD mapped to actuators
    predicted_force: np.ndarray  # (steps + 1, na) the feed-forward: the forces the curve needs
    end_effector: np.ndarray  # (frames, 3 * n_end_effectors) simulated at the frame times (NaN if not reached)
    actuator_lengths: np.ndarray  # (steps + 1, n linear) simulated
    base_tilt: np.ndarray  # (steps + 1,) rad between simulated and planned base z axes (0 for a fixed base)
    base_height_ratio: np.ndarray  # (steps + 1,) simulated / planned base height above the ground (1 for a fixed base)
    loop_gap: np.ndarray  # (steps + 1, n four-bars) m between coupler tip and rocker point in MuJoCo
    servo_angle_gap: np.ndarray  # (steps + 1, n four-bars) rad: MuJoCo's crank angle - comorph's servo angle of q


@dataclass(frozen=True)
class SimulationReport:
    timestep: float
    joint_error_rms: float  # rad, over all steps and joints (not the base)
    joint_error_max: float  # rad
    end_effector_error_rms: float  # m, distance to the targets at the frame times
    end_effector_error_max: float  # m
    base_error_rms: float  # m, base origin against its reference (0 for a fixed base)
    base_error_max: float  # m
    base_tilt_max: float  # rad
    fell: bool
    fell_reason: str  # "" when it did not fall
    stroke_violation_max: float  # m by which a linear actuator left [body, body + stroke]
    loop_gap_max: float  # m: largest opening of a four-bar loop in MuJoCo (0 without four-bars)
    servo_angle_gap_max: float  # rad: largest |MuJoCo crank angle - comorph servo angle|
    peak_simulated_force: dict[str, float]  # N or N·m per actuator
    peak_predicted_force: dict[str, float]
    correlation: dict[str, float]  # Pearson, simulated vs predicted, per actuator
    trace: SimulationTrace

    @property
    def mean_correlation(self) -> float:
        values = [v for v in self.correlation.values() if np.isfinite(v)]
        return float(np.mean(values)) if values else float("nan")

    @property
    def peak_simulated(self) -> float:
        """The largest simulated |force| of any actuator over the replay (N or N m)."""
        return max(self.peak_simulated_force.values(), default=0.0)

    @property
    def peak_simulated_p99(self) -> float:
        """The 99th percentile over the physics steps of the largest simulated |force| at each step:
        the peak without the 1 % of steps with the sharpest spikes (N or N m)."""
        largest = np.abs(self.trace.simulated_force).max(axis=1, initial=0.0)
        return float(np.percentile(largest, 99)) if largest.size else 0.0

    def summary(self) -> dict:
        """The report's figures without the trace, JSON-ready, SI units (simulation.json)."""
        figures = {field.name: getattr(self, field.name) for field in dataclasses.fields(self) if field.name != "trace"}
        correlation = {name: (value if math.isfinite(value) else None) for name, value in self.correlation.items()}
        return {
            **figures,
            "correlation": correlation,
            "mean_correlation": self.mean_correlation if math.isfinite(self.mean_correlation) else None,
            "peak_simulated": self.peak_simulated,
            "peak_simulated_p99": self.peak_simulated_p99,
            "peak_predicted": max(self.peak_predicted_force.values(), default=0.0),
            "duration_simulated": float(self.trace.times[-1]) if self.trace.times.size else 0.0,
        }


def pd_gains(inertia: np.ndarray, options: SimulationOptions) -> tuple[np.ndarray, np.ndarray]:
    """(Kp, Kd) per joint from the inertia each joint's servo moves."""
    w = options.natural_frequency
    return w**2 * inertia, 2.0 * options.damping_ratio * w * inertia


def servo_inertia(model: mujoco.MjModel, coordinates: MujocoCoordinates, q: np.ndarray, stance_feet: list[str]) -> np.ndarray:
    """Each joint's inertia at pose q: the diagonal of the joints' mass matrix, with a floating
    base following the joints so that the `stance_feet` stay where they are,
    v_base = -pinv(J_base) J_joints v_joints (least squares when the feet do not fix the base)."""
    data = mujoco.MjData(model)
    data.qpos[:] = coordinates.qpos(q)
    mujoco.mj_forward(model, data)
    mass_matrix = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass_matrix)
    joint_dof = coordinates.joint_dof
    N = np.zeros((model.nv, len(joint_dof)))  # joint velocities -> MuJoCo velocities
    N[joint_dof, np.arange(len(joint_dof))] = 1.0
    N[coordinates.mimic_dof, coordinates.mimic_master - coordinates.robot.n_base] = coordinates.mimic_multiplier  # a folded mimic moves with its joint
    if coordinates.free_dof is not None and stance_feet:
        base_dof = np.arange(coordinates.free_dof, coordinates.free_dof + 6)
        jacobian = np.zeros((3 * len(stance_feet), model.nv))
        for k, foot in enumerate(stance_feet):
            site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, end_effector_site(foot))
            mujoco.mj_jacSite(model, data, jacobian[3 * k : 3 * k + 3], None, site)
        N[base_dof] = -np.linalg.pinv(jacobian[:, base_dof]) @ jacobian[:, joint_dof]
    return np.diag(N.T @ mass_matrix @ N).copy()


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation; NaN when either profile is constant (it is then undefined)."""
    a, b = a - a.mean(), b - b.mean()
    norm = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b / norm) if norm > 1e-12 * max(1.0, len(a)) else float("nan")


def simulate(problem: CoDesignProblem, x: np.ndarray, options: SimulationOptions = SimulationOptions()) -> SimulationReport:
    """Replay x's motion on x's design in MuJoCo and measure how well it is tracked."""
    robot, plan, layout = problem.robot, problem.plan, problem.layout
    design = layout.design(x)
    max_timestep = options.max_timestep or (CONTACT_TIMESTEP if plan.contacts else FREE_TIMESTEP)
    substeps = math.ceil(plan.dt / max_timestep - 1e-9)
    timestep = plan.dt / substeps
    contacts = contacts_of(problem, x)
    model = mujoco.MjModel.from_xml_string(mjcf_text(robot, design, timestep, contacts))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # damping implicit: stiff servos on light links
    data = mujoco.MjData(model)
    coordinates = MujocoCoordinates(model, robot, design)
    act, joint_dof = actuator_indices(model, robot), coordinates.joint_dof
    joints = np.arange(robot.n_base, robot.nq)
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, end_effector_site(n)) for n in robot.end_effector_names]

    steps = substeps * (plan.frames - 1)
    times = np.arange(steps + 1) * timestep
    q_reference, _ = reference_motion(problem, x, times)
    # MuJoCo's step is semi-implicit: v_{n+1} = v_n + dt a(q_n, v_n), q_{n+1} = q_n + dt v_{n+1}, so
    # its velocities are those of the half steps, v_n ~ v(t_n - dt/2) (leapfrog), and the implicit
    # damping acts on v_{n+1} ~ v(t_n + dt/2). Read as velocities at t_n, the replay led the plan by
    # half a step (1 ms steps: the UR5's shoulder servo pushed 5 N m against it).
    # qd_half[n] = qd_ref(t_n - dt/2): v_n's reference, and the damping's during step n is qd_half[n + 1].
    qd_half = velocity_reference(problem, x, (np.arange(steps + 2) - 0.5) * timestep)
    predicted = reference_forces(problem, x, times)
    feed_forward = predicted if options.feed_forward else np.zeros_like(predicted)

    stance = [foot for foot, on in zip(plan.contact_names, plan.stance()[0]) if on]
    kp, kd = pd_gains(servo_inertia(model, coordinates, q_reference[0], stance), options)
    joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in robot.coordinate_joint_names]
    model.jnt_stiffness[joint_ids] = kp
    model.dof_damping[joint_dof] = kd
    data.qpos[:] = coordinates.qpos(q_reference[0])
    data.qvel[:] = coordinates.qvel(q_reference[0], qd_half[0])

    n_fourbars = len(robot.fourbar_indices)
    q = np.empty((steps + 1, robot.nq))
    pd_torque = np.empty((steps + 1, len(joints)))
    crank = np.empty((steps + 1, n_fourbars))
    loop_gap = np.empty((steps + 1, n_fourbars))
    end_effector = np.full((plan.frames, 3 * len(sites)), np.nan)
    stopped = ""  # why the replay ended early, if it did
    for n in range(steps + 1):
        # The servos: springs towards q_ref (MuJoCo's passive forces, computed in mj_step1),
        # damping towards qd_ref (the damping's -Kd qd is MuJoCo's, the Kd qd_ref an applied force).
        model.qpos_spring[coordinates.joint_qpos] = q_reference[n, joints]
        data.qfrc_applied[joint_dof] = kd * qd_half[n + 1, joints]
        data.ctrl[act] = feed_forward[n]
        mujoco.mj_step1(model, data)  # kinematics and passive forces at the current state
        q[n] = coordinates.q(data.qpos, q_reference[n])
        crank[n] = data.qpos[coordinates.crank_qpos]
        loop_gap[n] = coordinates.loop_gaps(data)
        spring = kp * (q_reference[n, joints] - q[n, joints])
        if n % substeps == 0:  # a frame time
            end_effector[n // substeps] = np.concatenate([data.site_xpos[s] for s in sites]) if sites else []
        if n == steps:
            pd_torque[n] = spring + kd * (qd_half[n, joints] - data.qvel[joint_dof])
            break
        mujoco.mj_step2(model, data)
        pd_torque[n] = spring + kd * (qd_half[n + 1, joints] - data.qvel[joint_dof])  # the damping acted on v_{n+1}
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0:  # MuJoCo reset the state: stop here
            stopped = f"the simulation became unstable at t = {times[n]:.3f} s"
            break
    done = n + 1  # steps recorded

    moment_arms = robot.moment_arms.map(done)(q[:done].T, design).full().reshape(robot.nv, done, robot.na)
    closed = np.isfinite(moment_arms).all(axis=(0, 2))  # a four-bar has no closure past its toggle
    if not closed.all():
        done = int(np.argmin(closed))
        stopped = f"a four-bar linkage reached a pose where comorph's loop cannot close at t = {times[done]:.3f} s"
        moment_arms = moment_arms[:, :done]
    q, pd_torque = q[:done], pd_torque[:done]
    simulated = feed_forward[:done].copy()
    for n in range(done):
        simulated[n] += np.linalg.lstsq(moment_arms[joints, n, :], pd_torque[n], rcond=None)[0]
    lengths = robot.actuator_lengths.map(done)(q.T, design).full().T
    servo_gap = np.zeros((done, n_fourbars))
    if n_fourbars:
        servo = robot.servo_angles.map(done)(q.T, design).full().T
        servo_gap = wrap_near(crank[:done], servo) - servo
    tilt, height_ratio = _base_posture(robot, q, q_reference[:done], 0.0 if contacts is None else contacts.ground_height)
    trace = SimulationTrace(times[:done], q, q_reference[:done], simulated, predicted[:done], end_effector, lengths, tilt, height_ratio, loop_gap[:done], servo_gap)
    return _report(problem, options, timestep, trace, layout.kappa(x), stopped)


def _base_posture(robot, q: np.ndarray, q_reference: np.ndarray, ground: float) -> tuple[np.ndarray, np.ndarray]:
    """(tilt, height ratio) of a floating base at every step: the angle between its simulated and
    planned z axes, and its height above the ground over the planned one."""
    if not robot.floating:
        return np.zeros(len(q)), np.ones(len(q))
    tilt = np.empty(len(q))
    for n, (sim, ref) in enumerate(zip(q, q_reference)):
        cosine = base_rotation(*sim[3:6])[:, 2] @ base_rotation(*ref[3:6])[:, 2]
        tilt[n] = math.acos(min(1.0, max(-1.0, cosine)))
    return tilt, (q[:, 2] - ground) / (q_reference[:, 2] - ground)


def _report(problem: CoDesignProblem, options: SimulationOptions, timestep: float, trace: SimulationTrace, kappa: np.ndarray, stopped: str) -> SimulationReport:
    robot = problem.robot
    joints = slice(robot.n_base, robot.nq)
    joint_error = np.abs(trace.q[:, joints] - trace.q_reference[:, joints])
    base_error = np.linalg.norm(trace.q[:, :3] - trace.q_reference[:, :3], axis=1) if robot.floating else np.zeros(len(trace.q))
    targets = target_vector(robot, problem.plan) * np.tile(kappa, len(robot.end_effector_names))  # the plan as scaled
    reached = ~np.isnan(trace.end_effector[:, 0]) if trace.end_effector.size else np.zeros(0, bool)  # frames simulated
    distances = np.linalg.norm((trace.end_effector - targets)[reached].reshape(int(reached.sum()), -1, 3), axis=2)
    reason = stopped or _fall_reason(robot, options, trace, joint_error)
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
        base_error_rms=float(np.sqrt(np.mean(base_error**2))),
        base_error_max=float(base_error.max()),
        base_tilt_max=float(trace.base_tilt.max()),
        fell=bool(reason),
        fell_reason=reason,
        stroke_violation_max=float(max(stroke, 0.0)),
        loop_gap_max=float(trace.loop_gap.max(initial=0.0)),
        servo_angle_gap_max=float(np.abs(trace.servo_angle_gap).max(initial=0.0)),
        peak_simulated_force={n: float(np.abs(trace.simulated_force[:, k]).max()) for k, n in enumerate(names)},
        peak_predicted_force={n: float(np.abs(trace.predicted_force[:, k]).max()) for k, n in enumerate(names)},
        correlation={n: pearson(trace.simulated_force[:, k], trace.predicted_force[:, k]) for k, n in enumerate(names)},
        trace=trace,
    )


def _fall_reason(robot, options: SimulationOptions, trace: SimulationTrace, joint_error: np.ndarray) -> str:
    """The first of the fall criteria the replay met (see the module docstring), or ""."""
    outside = (trace.q < robot.joint_lower - JOINT_RANGE_TOLERANCE) | (trace.q > robot.joint_upper + JOINT_RANGE_TOLERANCE)
    if outside.any():
        step, coordinate = np.argwhere(outside)[0]
        return f"{robot.coordinate_names[coordinate]} left its range at t = {trace.times[step]:.3f} s"
    if robot.floating:
        low = trace.base_height_ratio < options.fall_height_fraction
        if low.any():
            return f"the base dropped below {options.fall_height_fraction:g} of its planned height at t = {trace.times[np.argmax(low)]:.3f} s"
        tilted = trace.base_tilt > math.radians(options.fall_tilt_deg)
        if tilted.any():
            return f"the base tilted more than {options.fall_tilt_deg:g} degrees at t = {trace.times[np.argmax(tilted)]:.3f} s"
        return ""
    if joint_error.max() > options.fall_threshold:
        step, joint = np.unravel_index(np.argmax(joint_error > options.fall_threshold), joint_error.shape)
        return f"{robot.coordinate_joint_names[joint]} fell {options.fall_threshold} rad behind at t = {trace.times[step]:.3f} s"
    return ""


def simulation_table(name: str, reports: dict[str, SimulationReport], options: SimulationOptions, floating: bool = False, fourbars: bool = False) -> Table:
    """One column per replayed point ("initial", "final"): tracking, falls, peaks and correlation."""
    feed = "optimised forces as feed-forward" if options.feed_forward else "no feed-forward"
    table = Table(title=f"{name}: MuJoCo replay, PD at {options.natural_frequency:g} rad/s + {feed}, no balance control")
    table.add_column("", style="bold")
    for label in reports:
        table.add_column(label, justify="right")
    columns = list(reports.values())

    def row(title: str, cell) -> None:
        table.add_row(title, *[cell(r) for r in columns])

    row("physics step (ms)", lambda r: f"{1e3 * r.timestep:.4g}")
    row("joint error RMS / max (mrad)", lambda r: f"{1e3 * r.joint_error_rms:.3g} / {1e3 * r.joint_error_max:.3g}")
    row("end-effector error at frames RMS / max (mm)", lambda r: f"{1e3 * r.end_effector_error_rms:.3g} / {1e3 * r.end_effector_error_max:.3g}")
    if floating:
        row("base position error RMS / max (mm)", lambda r: f"{1e3 * r.base_error_rms:.3g} / {1e3 * r.base_error_max:.3g}")
        row("base tilt max (deg)", lambda r: f"{math.degrees(r.base_tilt_max):.3g}")
    if fourbars:
        row("four-bar loop gap max (mm)", lambda r: f"{1e3 * r.loop_gap_max:.3g}")
        row("crank vs comorph servo angle max (mrad)", lambda r: f"{1e3 * r.servo_angle_gap_max:.3g}")
    row("fell", lambda r: f"yes: {r.fell_reason}" if r.fell else "no")
    row("stroke exceeded by (mm)", lambda r: f"{1e3 * r.stroke_violation_max:.3g}")
    table.add_section()
    row("peak over all actuators simulated / predicted", lambda r: f"{max(r.peak_simulated_force.values()):.3g} / {max(r.peak_predicted_force.values()):.3g}")
    for actuator in columns[0].peak_simulated_force:
        row(f"{actuator} peak simulated / predicted", lambda r, a=actuator: f"{r.peak_simulated_force[a]:.3g} / {r.peak_predicted_force[a]:.3g}")
    table.add_section()
    for actuator in columns[0].correlation:
        row(f"{actuator} Pearson r", lambda r, a=actuator: f"{r.correlation[a]:.3f}")
    row("mean Pearson r", lambda r: f"{r.mean_correlation:.3f}")
    return table


def simulate_run(run: str | Path | RunPoints, options: SimulationOptions = SimulationOptions()) -> dict[str, dict[str, SimulationReport]]:
    """Replay a run's initial and final points (a run directory, or its points already loaded):
    {task: {"initial": report, "final": report}}, with the task "" for a single-task run."""
    points = run if isinstance(run, RunPoints) else load_run_points(run)
    return {name: {label: simulate(task, x, options) for label, x in points.points.items()} for name, task in task_problems(points.problem).items()}


SIMULATION_FILE = "simulation.json"
SIMULATION_UNITS = {
    "timestep": "s", "joint errors": "rad", "end-effector and base errors": "m", "base tilt": "rad",
    "stroke violation and loop gap": "m", "servo angle gap": "rad", "forces": "N (linear actuators) or N m (servos)",
}


def simulation_record(reports: dict[str, dict[str, SimulationReport]], options: SimulationOptions) -> dict:
    """What simulation.json holds: the options and, per point, the report's figures; a multi-task
    run's points per task under "tasks" (the single task is named "")."""
    points = {name: {label: report.summary() for label, report in by_point.items()} for name, by_point in reports.items()}
    record = {"options": dataclasses.asdict(options), "units": SIMULATION_UNITS}
    if list(points) == [""]:
        return {**record, "points": points[""]}
    return {**record, "tasks": {name: {"points": by_point} for name, by_point in points.items()}}


def write_simulation_json(directory: str | Path, reports: dict[str, dict[str, SimulationReport]], options: SimulationOptions) -> Path:
    """Write simulation.json into the run directory, atomically; returns its path."""
    path = Path(directory) / SIMULATION_FILE
    write_atomically(path, json.dumps(simulation_record(reports, options), indent=1))
    return path
