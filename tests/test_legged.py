"""Legged robots: optimised motions against the spec-built Pinocchio free flyer, contacts, friction,
cyclic plans, plan scale, gaits and plan files, symmetric designs (the floating base's inverse
dynamics and kinematics at random states are in test_dynamics)."""

import copy
import json

import numpy as np
import pytest
import yaml

import comorph
from comorph import EditMode, OptimizeOptions, SpecError, optimize
from comorph.examples import bundled_spec
from comorph.plan import plan_from_spec
from comorph.plan.gaits import gait_plan
from comorph.plan.motion_plan import finite_difference_operators
from comorph.problem.forces import friction_pyramid
from conftest import random_design
from pinocchio_reference import assert_physical

QUADRUPED = bundled_spec("quadruped_servo", "paper.yaml")  # the paper's walk, frames
BASE = yaml.safe_load(QUADRUPED.read_text())


def quadruped_with(edit=None):
    data = copy.deepcopy(BASE)
    if edit:
        edit(data)
    return comorph.parse_spec(data)


@pytest.fixture(scope="module")
def quadruped():
    return comorph.problem_from_spec(comorph.load_spec(QUADRUPED))


@pytest.fixture(scope="module")
def quadruped_x0(quadruped):
    return quadruped.initial_guess()


def test_walk_has_one_foot_in_swing_at_a_time_and_stance_feet_stay_put():
    plan = plan_from_spec(quadruped_with())
    stance = plan.stance()
    assert (stance.sum(axis=1) >= 3).all() and (~stance).any(axis=0).all()
    for k, name in enumerate(plan.contact_names):
        feet = plan.targets[name]
        for i in range(1, plan.frames):
            if stance[i - 1, k] and stance[i, k]:
                assert np.allclose(feet[i], feet[i - 1]) and feet[i, 2] == 0.0
        # One cycle: the foot advanced one step, as the base did, so the pose relative to the base repeats.
        assert np.allclose(feet[-1] - plan.base_position[-1], feet[0] - plan.base_position[0])


def test_footholds_from_body_length_and_stance_width():
    def by_body(d):
        gait = d["task"]["gait"]
        gait.pop("footholds")
        gait.update(feet=["lf_foot", "rf_foot", "lh_foot", "rh_foot"], body_length=0.2, stance_width=0.1)

    assert quadruped_with(by_body).task.gait.footholds == quadruped_with().task.gait.footholds


def test_an_optimised_base_trajectory_moves_off_the_plan_and_stays_feasible():
    spec = quadruped_with(lambda d: d["base"].update(optimize_trajectory=True))
    problem = comorph.problem_from_spec(spec)
    assert "base_tracking" not in problem.equalities.offsets
    x0 = problem.initial_guess()
    result = optimize(problem, x0, OptimizeOptions(mode=EditMode.MOTION, iterations=5))
    moved = np.abs(problem.layout.q(result.x)[:, :6] - problem.layout.q(x0)[:, :6]).max()
    assert moved > 1e-6
    assert_physical(problem, result.x)  # the base off its plan, and still the dynamics balance
    assert problem.peak_actuator_force(result.x) < problem.peak_actuator_force(x0)


def test_trot_swings_diagonal_pairs():
    gait = quadruped_with().task.gait.model_copy(update={"type": "trot"})
    plan = gait_plan(gait, 13)
    swing = {name: ~c for name, c in plan.contacts.items()}
    assert np.array_equal(swing["lf_foot"], swing["rh_foot"]) and np.array_equal(swing["rf_foot"], swing["lh_foot"])
    assert not (swing["lf_foot"] & swing["rf_foot"]).any()


def test_cyclic_differences_are_exact_on_a_periodic_motion_with_drift():
    frames, dt = 13, 0.1
    period = (frames - 1) * dt
    t = np.arange(frames) * dt
    D1, D2 = finite_difference_operators(frames, dt, cyclic=True)
    joint = np.sin(2 * np.pi * t / period)  # periodic: q[N-1] = q[0]
    base = 0.5 * t + 0.1 * np.sin(2 * np.pi * t / period)  # drifts forward one step per cycle
    h = 2 * np.pi * dt / period
    # Central differences of a sine: exact up to the known factors sin(h)/h and (2 - 2 cos h)/h^2.
    expected_velocity = (2 * np.pi / period) * np.cos(2 * np.pi * t / period) * np.sin(h) / h
    expected_acceleration = -((2 * np.pi / period) ** 2) * np.sin(2 * np.pi * t / period) * (2 - 2 * np.cos(h)) / h**2
    assert np.allclose(D1 @ joint, expected_velocity, atol=1e-12)
    assert np.allclose(D2 @ joint, expected_acceleration, atol=1e-10)
    assert np.allclose(D1 @ base, 0.5 + 0.1 * expected_velocity, atol=1e-12)  # the drift's constant speed is kept
    assert np.allclose(D2 @ base, 0.1 * expected_acceleration, atol=1e-10)


def test_initial_motion_is_feasible_with_forces_inside_the_cones(quadruped, quadruped_x0):
    x = quadruped_x0
    assert quadruped.constraint_error(x) <= 1e-12 and quadruped.inequality_violation(x) == 0.0
    forces = quadruped.layout.contact_forces(x)
    G = friction_pyramid(quadruped.plan.friction_coefficient)
    stance = quadruped.layout.stance
    assert (np.einsum("ij,fcj->fci", G, forces)[stance] >= -1e-9).all()
    assert np.all(forces[~stance] == 0.0)
    # Contact forces carry the robot: over the cycle they average its weight.
    weight = quadruped.robot.total_mass(quadruped.robot.design_values) * 9.81
    assert np.mean(forces[:-1, :, 2].sum(axis=1)) == pytest.approx(weight, rel=0.05)
    q = quadruped.layout.q(x)
    assert np.allclose(q[0, 6:], q[-1, 6:], atol=1e-12)  # cyclic in the joints


def test_every_accepted_iteration_keeps_contacts_friction_and_the_dynamics(quadruped, quadruped_x0):
    """Each accepted point re-checked from the spec with the Pinocchio twin: the equation of motion
    (RNEA of the spec-built free-flyer model = servo torques + foot Jacobians^T contact forces, qd and
    qdd from the plan's finite-difference operators) at every frame, every spec limit and friction
    pyramid, stance feet on the ground, the base on its plan, cyclic joints."""
    checked = []
    spec, layout, plan = quadruped.robot.spec, quadruped.layout, quadruped.plan

    def check(record, x):
        reference = assert_physical(quadruped, x)  # EOM, spec limits, friction, feet on targets, base on plan
        forces, q = layout.contact_forces(x), layout.q(x)
        assert np.all(forces[~layout.stance] == 0.0) and np.all(forces[layout.stance][:, 2] > 0.0)
        feet = {ee.name: ee for ee in spec.end_effectors}
        for i in range(plan.frames):
            down = [feet[name] for name, on in zip(plan.contact_names, layout.stance[i]) if on]
            assert np.allclose(reference.world_points(q[i], down)[:, 2], 0.0, atol=1e-9)  # stance feet on the ground
        assert np.allclose(q[0, 6:], q[-1, 6:], atol=1e-9)  # cyclic frames coincide
        checked.append(record.iteration)

    result = optimize(quadruped, quadruped_x0, OptimizeOptions(iterations=4), on_iteration=check)
    assert checked and quadruped.peak_actuator_force(result.x) < quadruped.peak_actuator_force(quadruped_x0)


def test_symmetric_legs_share_their_lengths_so_mirrored_poses_give_mirrored_feet(quadruped):
    robot = quadruped.robot
    rng = np.random.default_rng(2)
    design = random_design(robot, rng)
    names = robot.coordinate_names
    q = np.zeros(robot.nq)
    left = [k for k, n in enumerate(names) if n.startswith("lf_") or n.startswith("lh_")]
    for k in left:
        q[k] = rng.uniform(-1, 1)
        mirror = names.index("r" + names[k][1:])
        q[mirror] = -q[k] if "roll" in names[k] else q[k]
    feet = dict(zip(robot.end_effector_names, robot.end_effector_positions(q, design).full().reshape(-1, 3)))
    for foot in ("f_foot", "h_foot"):
        assert np.allclose(feet["l" + foot] * [1, -1, 1], feet["r" + foot], atol=1e-12)


def test_plan_scale_scales_the_plan_and_its_columns_match_finite_differences():
    spec = quadruped_with(lambda d: d["task"].update(plan_scale={"lower": [0.8, 1.0, 0.9], "upper": [1.3, 1.0, 1.1]}))
    problem = comorph.problem_from_spec(spec)
    x = problem.initial_guess()
    kappa = problem.layout.plan_scale_index
    assert np.allclose(x[kappa], 1.0)
    step = 1e-6
    for s in problem.equalities.sets:
        J = s.jacobian(x, problem.layout.size).toarray()
        for k in kappa:
            e = np.zeros_like(x)
            e[k] = step
            assert np.allclose(J[:, k], (s.calc(x + e) - s.calc(x - e)) / (2 * step), atol=1e-6), s.name
        # Contact-force columns too (they enter the equation of motion through J^T f).
        forces = problem.layout.contact_force_index[problem.layout.stance].ravel()[:12]
        for k in forces:
            e = np.zeros_like(x)
            e[k] = step
            assert np.allclose(J[:, k], (s.calc(x + e) - s.calc(x - e)) / (2 * step), atol=1e-6), s.name
    # A step of kappa_x stretches the step length, and the run stays feasible; kappa_y, whose
    # bounds coincide, stays exactly at 1 and does not block the steps.
    result = optimize(problem, x, OptimizeOptions(mode=EditMode.FORCE, iterations=3))
    assert len(result.history) == 3, result.message
    assert_physical(problem, result.x)  # feet on the kappa-scaled plan, dynamics and limits from the spec
    assert abs(result.x[kappa[1]] - 1.0) <= 1e-12


def test_a_plan_file_in_csv_or_yaml_gives_the_same_plan_as_the_gait(tmp_path):
    spec = quadruped_with()
    plan = plan_from_spec(spec)
    feet = plan.contact_names
    rows = []
    for i in range(plan.frames):
        row = {"base_x": plan.base_position[i, 0], "base_y": plan.base_position[i, 1], "base_z": plan.base_position[i, 2]}
        for foot in feet:
            row.update({f"{foot}_{a}": plan.targets[foot][i, k] for k, a in enumerate("xyz")})
            row[f"{foot}_contact"] = int(plan.contacts[foot][i])
        rows.append(row)
    header = list(rows[0])
    (tmp_path / "plan.csv").write_text(",".join(header) + "\n" + "\n".join(",".join(repr(float(r[h])) for h in header) for r in rows) + "\n")
    yaml_plan = {"base_position": plan.base_position.tolist(), "feet": {f: plan.targets[f].tolist() for f in feet}, "contacts": {f: plan.contacts[f].astype(int).tolist() for f in feet}}
    (tmp_path / "plan.yaml").write_text(yaml.safe_dump(yaml_plan))
    for name in ("plan.csv", "plan.yaml"):
        data = copy.deepcopy(BASE)
        del data["task"]["gait"]
        data["task"]["plan_file"] = name
        (tmp_path / "spec.yaml").write_text(yaml.safe_dump(data))
        read = plan_from_spec(comorph.load_spec(tmp_path / "spec.yaml"))
        assert np.allclose(read.base_position, plan.base_position) and np.allclose(read.base_orientation, plan.base_orientation)
        for foot in feet:
            assert np.allclose(read.targets[foot], plan.targets[foot]) and np.array_equal(read.contacts[foot], plan.contacts[foot])


def test_result_json_reports_each_actuator_group(tmp_path):
    import json
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", str(QUADRUPED), "--iterations", "2", "--no-report", "--no-verify", "--out", str(tmp_path)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    result = json.loads((tmp_path / "result.json").read_text())
    spec = comorph.load_spec(tmp_path / "spec.yaml")
    tau = np.abs(np.array(result["final"]["tau"]))
    names = [a.name for a in spec.actuators]
    # Each group's peak is the largest |force| of the spec's members of that group, over the motion.
    expected = {group: tau[:, [names.index(m) for m in members]].max() for group, members in spec.actuator_groups.items()}
    assert result["final"]["peak_per_group"] == pytest.approx(expected, rel=1e-12)
    assert expected["front"] != pytest.approx(expected["rear"], rel=1e-3)  # the groups are told apart


def _explicit_plan(data, flight_frame):
    """Replace the gait by an explicit plan (standing still) whose feet all lift at one frame."""
    del data["task"]["gait"]
    feet = {"lf_foot": (0.1, 0.05), "rf_foot": (0.1, -0.05), "lh_foot": (-0.1, 0.05), "rh_foot": (-0.1, -0.05)}
    data["task"]["base_position"] = [[0.0, 0.0, 0.2]] * 13
    data["task"]["targets"] = {f: [[x, y, 0.0]] * 13 for f, (x, y) in feet.items()}
    data["task"]["contacts"] = {f: [0 if k == flight_frame else 1 for k in range(13)] for f in feet}


BAD = {
    "floating base without a size": (lambda d: d["base"].pop("mass"), "base.mass"),
    "contact on an unknown foot": (lambda d: d["task"].update(contacts={"tail": [1] * 13}), "task.contacts.tail"),
    "schedule of the wrong length": (lambda d: d["task"].update(contacts={"lf_foot": [1] * 12}), "task.contacts.lf_foot"),
    "gait foothold of an unknown foot": (lambda d: d["task"]["gait"]["footholds"].update(paw=[0.1, 0.1]), "task.gait.footholds.paw"),
    "swing order missing a foot": (lambda d: d["task"]["gait"].update(order=["lf_foot", "rf_foot", "lh_foot"]), "task.gait.order"),
    "plan scale bounds reversed": (lambda d: d["task"].update(plan_scale={"lower": [1.2, 1, 1], "upper": [1.0, 1, 1]}), "task.plan_scale"),
    "unknown actuator in a group": (lambda d: d["actuator_groups"].update(tail=["tail_servo"]), "actuator_groups.tail"),
    "a frame with no foot on the ground": (lambda d: _explicit_plan(d, flight_frame=5), "task.contacts"),
    "friction coefficient not positive": (lambda d: d["task"].update(friction_coefficient=0.0), "task.friction_coefficient"),
    "base trajectory of the wrong length": (lambda d: (d["task"].pop("gait"), d["task"].update(base_position=[[0, 0, 0.2]] * 12)), "task.base_position"),
    "gait without footholds or body": (lambda d: d["task"]["gait"].pop("footholds"), "task.gait.footholds"),
}


@pytest.mark.parametrize("name", BAD)
def test_bad_legged_specs_name_the_field(name):
    edit, field = BAD[name]
    with pytest.raises(SpecError) as error:
        comorph.problem_from_spec(quadruped_with(edit))
    assert str(error.value).startswith(field) and "\n" not in str(error.value)


def test_a_missing_plan_file_is_a_one_line_error(tmp_path):
    data = copy.deepcopy(BASE)
    del data["task"]["gait"]
    data["task"]["plan_file"] = "nowhere.csv"
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(SpecError, match=r"task.plan_file: no such file"):
        plan_from_spec(comorph.load_spec(tmp_path / "spec.yaml"))


def test_a_run_of_a_plan_file_task_continues_from_anywhere(tmp_path, monkeypatch):
    """The run's spec.yaml keeps the plan file's absolute path, so --from-run works from any
    directory, and the design.yaml it writes (joints only in initial_pose_deg) reads back."""
    from typer.testing import CliRunner

    from comorph.cli import app

    plan = plan_from_spec(quadruped_with())
    yaml_plan = {"base_position": plan.base_position.tolist(), "feet": {f: plan.targets[f].tolist() for f in plan.contact_names}, "contacts": {f: plan.contacts[f].astype(int).tolist() for f in plan.contact_names}}
    (tmp_path / "plans").mkdir()
    (tmp_path / "plans" / "walk.yaml").write_text(yaml.safe_dump(yaml_plan))
    data = copy.deepcopy(BASE)
    del data["task"]["gait"]
    data["task"]["plan_file"] = "plans/walk.yaml"
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(data))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    first = CliRunner().invoke(app, ["optimize", str(tmp_path / "spec.yaml"), "--iterations", "2", "--no-report", "--no-verify", "--out", str(tmp_path / "run1")])
    assert first.exit_code == 0, first.output
    second = CliRunner().invoke(app, ["optimize", "--from-run", str(tmp_path / "run1"), "--iterations", "1", "--no-report", "--no-verify", "--out", str(tmp_path / "run2")])
    assert second.exit_code == 0, second.output
    design = comorph.load_spec(tmp_path / "run1" / "design.yaml")
    assert len(design.task.initial_pose_deg) == len(design.links)
    assert json.loads((tmp_path / "run1" / "result.json").read_text())["solver"] == "edit steps (active-set QP)"
