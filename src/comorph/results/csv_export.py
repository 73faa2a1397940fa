"""The motion of one design as CSV, one row per frame, ready to replay on servos or actuators.

Columns, each name ending in its unit: `time_s`; per joint `<joint>_q_rad`, `<joint>_qd_rad_per_s`,
`<joint>_qdd_rad_per_s2` (velocities and accelerations by the same finite-difference stencils
the equation of motion uses); per actuator `<name>_force_N` (linear) or `<name>_torque_N_m`
(rotary), positive extending a linear actuator; per linear actuator `<name>_length_m`.
The robot has a fixed base and no contacts, so there are no contact-force columns.
Values are written with full precision (they read back as the same floats).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from comorph.problem.problem import CoDesignProblem
from comorph.results.design_bodies import require_fixed_base


def motion_columns(problem: CoDesignProblem, x: np.ndarray) -> dict[str, np.ndarray]:
    """Column name -> values over frames, in the order written."""
    robot = problem.robot
    require_fixed_base(robot)  # a floating base's coordinates are not joints (and not all radians)
    q, qd, qdd = problem.equation_of_motion.motion_derivatives(x)
    tau = problem.layout.tau(x)
    lengths = problem.stroke.lengths(x)  # (frames, linear actuators)
    columns = {"time_s": problem.plan.times}
    for suffix, values in (("q_rad", q), ("qd_rad_per_s", qd), ("qdd_rad_per_s2", qdd)):
        for j, joint in enumerate(robot.joint_names):
            columns[f"{joint}_{suffix}"] = values[:, j]
    for k, actuator in enumerate(robot.actuators):
        unit = "force_N" if actuator.kind == "linear" else "torque_N_m"
        columns[f"{actuator.name}_{unit}"] = tau[:, k]
    for column, k in enumerate(robot.linear_actuator_indices):
        columns[f"{robot.actuator_names[k]}_length_m"] = lengths[:, column]
    return columns


def motion_csv_text(problem: CoDesignProblem, x: np.ndarray) -> str:
    columns = motion_columns(problem, x)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in zip(*columns.values()):
        writer.writerow([repr(float(v)) for v in row])
    return buffer.getvalue()


def write_motion_csv(problem: CoDesignProblem, x: np.ndarray, path: str | Path) -> Path:
    path = Path(path)
    path.write_text(motion_csv_text(problem, x))
    return path
