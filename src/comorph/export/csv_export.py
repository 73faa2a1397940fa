"""The motion of one design as CSV, sampled densely along the motion curve, ready to replay on servos
or actuators.

One row per sample of `problem.motion_curve(x)` on a uniform grid at `rate_hz` (default 1 kHz) from
the first frame to the last, both included (`QuinticTrajectory.sample`: duration x rate + 1 rows,
the spacing at most 1 / rate): the curve the optimiser, the replay and the verification read, with
its exact derivatives; forces and contact forces as `problem.forces_at` gives them between the force
nodes (linear between nodes).

Columns, each name ending in its unit: `time_s`; per coordinate `<name>_q_<unit>`,
`<name>_qd_<unit>_per_s`, `<name>_qdd_<unit>_per_s2`, where a floating base's coordinates come
first (`base_x`, `base_y`, `base_z` in m, `base_yaw`, `base_pitch`, `base_roll` in rad, Z-Y-X) and
then the joints (rad); per actuator `<name>_force_N` (linear) or `<name>_torque_N_m` (rotary,
four-bar servo), positive extending a linear actuator; per linear actuator `<name>_length_m`; per
four-bar `<name>_servo_angle_rad` (what the servo is commanded to); per contact of the plan
`<foot>_fx_N`, `<foot>_fy_N`, `<foot>_fz_N`, the contact force on the foot in world axes, zero in
swing. Values are written with full precision (they read back as the same floats).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from comorph.problem.problem import CoDesignProblem

DEFAULT_RATE_HZ = 1000.0  # rows per second of motion


def motion_columns(problem: CoDesignProblem, x: np.ndarray, rate_hz: float = DEFAULT_RATE_HZ) -> dict[str, np.ndarray]:
    """Column name -> values over the samples, in the order written."""
    robot, layout = problem.robot, problem.layout
    design = layout.design(x)
    times, q, qd, qdd = problem.motion_curve(x).sample(rate_hz)
    tau, forces = problem.forces_at(x, times)  # forces: (samples, contacts, 3), zero in swing
    samples = len(times)
    lengths = robot.actuator_lengths.map(samples)(q.T, design).full().T  # (samples, linear actuators)
    columns = {"time_s": times}
    for name, values in (("q", q), ("qd", qd), ("qdd", qdd)):
        for j, coordinate in enumerate(robot.coordinate_names):
            unit = "m" if robot.coordinate_is_length[j] else "rad"
            unit += {"q": "", "qd": "_per_s", "qdd": "_per_s2"}[name]
            columns[f"{coordinate}_{name}_{unit}"] = values[:, j]
    for k, actuator in enumerate(robot.actuators):
        unit = "force_N" if actuator.exerts_force else "torque_N_m"
        columns[f"{actuator.name}_{unit}"] = tau[:, k]
    for column, k in enumerate(robot.linear_actuator_indices):
        columns[f"{robot.actuator_names[k]}_length_m"] = lengths[:, column]
    if robot.fourbar_indices:
        servo = robot.servo_angles.map(samples)(q.T, design).full().T
        for column, k in enumerate(robot.fourbar_indices):
            columns[f"{robot.actuator_names[k]}_servo_angle_rad"] = servo[:, column]
    for c, foot in enumerate(problem.plan.contact_names):
        for a, axis in enumerate("xyz"):
            columns[f"{foot}_f{axis}_N"] = forces[:, c, a]
    return columns


def motion_csv_text(problem: CoDesignProblem, x: np.ndarray, rate_hz: float = DEFAULT_RATE_HZ) -> str:
    columns = motion_columns(problem, x, rate_hz)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in zip(*columns.values()):
        writer.writerow([repr(float(v)) for v in row])
    return buffer.getvalue()


def write_motion_csv(problem: CoDesignProblem, x: np.ndarray, path: str | Path, rate_hz: float = DEFAULT_RATE_HZ) -> Path:
    path = Path(path)
    path.write_text(motion_csv_text(problem, x, rate_hz))
    return path
