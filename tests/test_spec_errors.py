"""Bad input gives one line naming the field and the fix; implausible magnitudes warn."""

import copy
import importlib
import subprocess
import sys
import time
import warnings

import numpy as np
import pytest
import yaml

import comorph
import comorph.examples
import comorph.spec
from comorph import SpecError, SpecWarning, TaskError
from conftest import MANIPULATOR

BASE = yaml.safe_load(MANIPULATOR.read_text())


def broken(edit):
    data = copy.deepcopy(BASE)
    edit(data)
    return data


def parse(data):
    return comorph.parse_spec(data)


def prismatic(joint: dict, **limits) -> dict:
    """The joint made prismatic: its limits in degrees dropped, `limits` (m) given."""
    for field in ("lower_deg", "upper_deg", "velocity_limit_deg_s", "acceleration_limit_deg_s2"):
        joint.pop(field, None)
    joint.update(type="prismatic", **limits)
    return joint


CASES = {
    "missing field": (lambda d: d["links"][0].pop("density"), "links[0].density", "missing"),
    "negative length": (lambda d: d["links"][2].__setitem__("length", -0.3), "links[2].length", "positive"),
    "unknown joint name": (lambda d: d["actuators"].append({"type": "rotary", "name": "servo", "joint": "elbow"}), "actuators[4].joint", "unknown joint 'elbow'"),
    "attachment on a missing link": (lambda d: d["actuators"][0]["attach_to"].__setitem__("link", "link9"), "actuators[0].attach_to.link", "unknown link 'link9'"),
    "unknown parameter": (lambda d: d["links"][0].__setitem__("length", "l1"), "links[0].length", "unknown design parameter 'l1'"),
    "unknown parent": (lambda d: d["links"][1].__setitem__("parent", "torso"), "links[1].parent", "unknown link 'torso'"),
    "bounds reversed": (lambda d: d["parameters"]["link1_length"].update(lower=0.5, upper=0.1), "parameters.link1_length", "lower"),
    "value outside bounds": (lambda d: d["parameters"]["link1_length"].update(value=0.9), "parameters.link1_length", "outside"),
    "wrong number of targets": (lambda d: d["task"]["targets"]["hand"].pop(), "task.targets.hand", "6 positions for 7 frames"),
    "misspelt field": (lambda d: d["links"][0].__setitem__("lenght", 0.2), "links[0].lenght", "not a known field"),
    "wrong actuator type": (lambda d: d["actuators"][0].__setitem__("type", "pneumatic"), "actuators[0].type", "'pneumatic' is not one of"),
    "unused parameter": (lambda d: d["parameters"].__setitem__("spare", {"value": 0.1, "lower": 0, "upper": 1}), "parameters.spare", "not used"),
    # Prismatic joints: limits in metres, never degrees; the actuator kind must fit the joint.
    "prismatic joint with degrees": (lambda d: d["links"][0]["joint"].update(type="prismatic", lower=0.0, upper=0.1), "links[0].joint.lower_deg", "revolute joint's limit (degrees), but this joint is prismatic"),
    "prismatic joint without range": (lambda d: prismatic(d["links"][1]["joint"]), "links[1].joint.lower", "prismatic joint needs its position range"),
    "prismatic range reversed": (lambda d: prismatic(d["links"][1]["joint"], lower=0.2, upper=0.1), "links[1].joint.lower", "is not below upper"),
    "revolute joint with metres": (lambda d: d["links"][1]["joint"].update(velocity_limit=0.5), "links[1].joint.velocity_limit", "prismatic joint's limit (metres), but this joint is revolute"),
    "servo on a prismatic joint": (lambda d: (prismatic(d["links"][1]["joint"], lower=0.0, upper=0.1), d["actuators"].append({"type": "rotary", "name": "servo", "joint": d["links"][1]["joint"]["name"]})), "actuators[4].joint", "is prismatic, and a rotary actuator turns a revolute joint"),
    "prismatic motor on a revolute joint": (lambda d: d["actuators"].append({"type": "prismatic", "name": "motor", "joint": d["links"][1]["joint"]["name"]}), "actuators[4].joint", "is revolute, and a prismatic actuator pushes along a prismatic joint"),
    # An offset may name a parameter negated or plus a constant; a length must name it plainly.
    "negated length": (lambda d: d["links"][0].__setitem__("length", "-link1_length"), "links[0].length", "is not a plain parameter name, and a length must be one"),
    "unknown negated parameter": (lambda d: d["links"][1]["joint"].__setitem__("offset", [0.0, "-spare + 0.1", 0.0]), "links[1].joint.offset[1]", "unknown design parameter '-spare + 0.1'"),
    "prismatic range too short": (lambda d: prismatic(d["links"][1]["joint"], lower=0.1, upper=0.1005), "links[1].joint", "shorter than 0.001 m"),
}


@pytest.mark.parametrize("name", CASES)
def test_bad_spec_names_the_field_in_one_line(name):
    edit, field, words = CASES[name]
    with pytest.raises(SpecError) as error:
        comorph.build_robot(parse(broken(edit)))
    message = str(error.value)
    assert message.startswith(field), message
    assert words in message
    assert "\n" not in message


def test_a_length_meant_in_centimetres_warns_naming_the_field():
    data = broken(lambda d: d["links"][3].__setitem__("length", 30.0))
    with pytest.warns(SpecWarning, match=r"links\[3\]\.length = 30.0 m looks too large"):
        parse(data)


def test_a_plausible_spec_does_not_warn():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parse(copy.deepcopy(BASE))


def test_an_unreachable_target_is_a_task_error_naming_the_frame():
    data = broken(lambda d: d["task"]["targets"]["hand"].__setitem__(3, [1.5, 0.0, 0.2]))
    problem = comorph.problem_from_spec(parse(data))
    with pytest.raises(TaskError, match=r"frame 3 is unreachable"):
        problem.initial_guess()


def test_a_target_off_the_plane_of_a_planar_arm_is_a_task_error():
    data = broken(lambda d: d["task"]["targets"]["hand"].__setitem__(0, [0.3, 0.05, 0.4]))
    problem = comorph.problem_from_spec(parse(data))
    with pytest.raises(TaskError, match=r"cannot move this point along y; set every y to 0"):
        problem.initial_guess()


@pytest.mark.parametrize("name", ["negative length", "attachment on a missing link", "missing field"])
def test_cli_prints_one_line_and_no_traceback(tmp_path, name):
    edit, field, _ = CASES[name]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(broken(edit)))
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", str(path), "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert run.returncode == 2
    assert "Traceback" not in run.stderr + run.stdout
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {field}"), run.stderr


def test_cli_reports_an_unreachable_target_in_one_line(tmp_path):
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(broken(lambda d: d["task"]["targets"]["hand"].__setitem__(6, [1.6, 0.0, 0.0]))))
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", str(path), "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.strip().startswith("error: task.targets: frame 6 is unreachable")


def test_cli_rejects_a_missing_spec_file(tmp_path):
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", str(tmp_path / "nope.yaml")], capture_output=True, text=True)
    assert run.returncode == 2 and "no such spec file" in run.stderr and "Traceback" not in run.stderr


def test_a_nan_in_the_spec_names_the_field():
    with pytest.raises(SpecError, match=r"^links\[0\]\.width"):
        parse(broken(lambda d: d["links"][0].__setitem__("width", float("nan"))))


# Issue 13: every input that gave a traceback or a hang on main is one line naming the field, found
# before any heavy work. Each test is one site the fuzzer found (tests/test_spec_fuzz.py).

QUADRUPED = yaml.safe_load(comorph.examples.bundled_spec("quadruped_servo", "paper.yaml").read_text())
TETRABOT = comorph.examples.bundled_spec("tetrabot", "both.yaml")


def one_line_error(action, field: str, words: str = "", seconds: float = 5.0) -> str:
    """The SpecError that `action` raises: starts with `field`, holds `words`, one printable line, fast."""
    start = time.perf_counter()
    with pytest.raises(SpecError) as error:
        action()
    message = str(error.value)
    assert time.perf_counter() - start < seconds, f"took {time.perf_counter() - start:.1f} s"
    assert message.startswith(field), message[:300]
    assert words in message, message[:300]
    assert "\n" not in message and len(message) < 1500, message[:300]
    message.encode("utf-8")  # no lone surrogate left in it
    return message


def load_text(tmp_path, content: str | bytes, name: str = "spec.yaml"):
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return lambda: comorph.load_spec(path)


def test_a_spec_that_is_not_utf8_names_the_byte(tmp_path):
    one_line_error(load_text(tmp_path, b"name: \xff\xfe arm\n"), str(tmp_path / "spec.yaml"), "is not UTF-8 text (byte 0xff at offset 6)")


@pytest.mark.parametrize("nesting", ["[" * 5000 + "]" * 5000, "{a: " * 5000 + "1" + "}" * 5000, "".join("  " * k + "- \n" for k in range(200)) + "  " * 200 + "- 1\n"])
def test_deep_nesting_is_refused_before_parsing(tmp_path, nesting):
    message = one_line_error(load_text(tmp_path, "name: " + nesting if nesting[0] != " " else "name:\n" + nesting), str(tmp_path / "spec.yaml"))
    assert "nested more than 32 levels" in message or "is not valid YAML" in message  # libyaml has a limit of its own


def test_a_spec_file_over_the_size_limit_is_refused(tmp_path):
    one_line_error(load_text(tmp_path, "# " + "x" * (comorph.spec.MAX_YAML_BYTES) + "\nname: arm\n"), str(tmp_path / "spec.yaml"), "is larger than 4 MiB")


def _multi_task(tmp_path, rolling: str):
    data = yaml.safe_load(TETRABOT.read_text())
    data["tasks"]["rolling"] = {"spec": rolling}
    return data


def test_a_task_that_refers_to_its_own_spec_is_refused(tmp_path):
    path = tmp_path / "both.yaml"
    path.write_text(yaml.safe_dump(_multi_task(tmp_path, "both.yaml")))
    one_line_error(lambda: comorph.load_spec(path), "tasks.rolling.spec", "'both.yaml' is itself a multi-task spec", seconds=2.0)


def test_tasks_that_refer_to_each_other_in_a_cycle_are_refused(tmp_path):
    (tmp_path / "a.yaml").write_text(yaml.safe_dump(_multi_task(tmp_path, "b.yaml")))
    (tmp_path / "b.yaml").write_text(yaml.safe_dump(_multi_task(tmp_path, "a.yaml")))
    one_line_error(lambda: comorph.load_spec(tmp_path / "a.yaml"), "tasks.rolling.spec", "'b.yaml' is itself a multi-task spec", seconds=2.0)


def _alias_bomb(levels: int) -> str:
    """A flow list whose last entry expands to 9^(levels + 1) strings."""
    return "[&a0 [x, x, x, x, x, x, x, x, x], " + ", ".join(f"&a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels + 1)) + "]"


def test_an_alias_bomb_is_refused_before_it_expands(tmp_path):
    text = MANIPULATOR.read_text().replace("type: linear", f"type: {_alias_bomb(9)}", 1)
    one_line_error(load_text(tmp_path, text), str(tmp_path / "spec.yaml"), "expands to more than 200000 values", seconds=2.0)


def test_a_small_alias_bomb_in_a_discriminator_is_echoed_cut_short(tmp_path):
    text = MANIPULATOR.read_text().replace("type: linear", f"type: {_alias_bomb(3)}", 1)  # 8 MB as a string on main
    message = one_line_error(load_text(tmp_path, text), "actuators[0].type", "is not one of")
    assert len(message) < 300, message


def test_an_alias_inside_the_node_it_names_is_refused(tmp_path):
    text = MANIPULATOR.read_text().replace("type: linear", "type: &loop [*loop]", 1)
    one_line_error(load_text(tmp_path, text), str(tmp_path / "spec.yaml"), "inside the node it names")


@pytest.mark.parametrize("name, words", [("a\nb", "'a\\nb'"), ("\ud800", "'\\ud800'"), ("x" * 500, "xxx..."), ("", "''")])
def test_a_name_that_is_not_one_printable_line_is_refused_and_echoed_safely(name, words):
    message = one_line_error(lambda: parse(broken(lambda d: d["links"][0]["joint"].__setitem__("name", name))), "links[0].joint.name", words)
    assert "printable characters on one line" in message


def test_an_unknown_name_is_echoed_escaped_and_cut_short():
    message = one_line_error(lambda: parse(broken(lambda d: d["actuators"][0]["attach_to"].__setitem__("link", "a\nb\ud800" + "y" * 300))), "actuators[0].attach_to.link", "unknown link 'a\\nb\\ud800yyy")
    assert "y" * 100 not in message


@pytest.mark.parametrize("frames", [100_000, 2**63])
def test_frames_have_an_upper_bound(frames):
    # 1e5 frames asked for 74.5 GiB on main; 2^63 gave an IndexError in plan/gaits.py.
    data = copy.deepcopy(QUADRUPED)
    data["task"]["frames"] = frames
    one_line_error(lambda: comorph.parse_spec(data), "task.frames", "is more than 1000")


def test_collocation_nodes_have_an_upper_bound():
    data = broken(lambda d: d["task"].update(transcription="hermite", collocation=20))
    data["task"]["frames"] = 500
    data["task"]["targets"]["hand"] = data["task"]["targets"]["hand"][:1] * 500
    one_line_error(lambda: parse(data), "task.collocation", "make 10480 nodes, more than 5000")


def test_a_stroke_shorter_than_the_margin_is_refused():
    # It passed validation and failed in CasADi's IK ("LBG > UBG") on main.
    one_line_error(lambda: parse(broken(lambda d: d["actuators"][0].__setitem__("stroke", 5e-5))), "actuators[0].stroke", "shorter than 0.001 m")


def test_a_joint_range_narrower_than_the_margin_is_refused():
    one_line_error(lambda: parse(broken(lambda d: d["links"][1]["joint"].update(lower_deg=10.0, upper_deg=10.001))), "links[1].joint", "narrower than 0.1 deg")


def test_a_trot_with_one_foothold_is_refused():
    data = copy.deepcopy(QUADRUPED)
    data["task"]["gait"].update(type="trot", footholds={"lf_foot": [0.1, 0.05]})
    data["task"]["gait"].pop("order")
    one_line_error(lambda: comorph.parse_spec(data), "task.gait.footholds", "a trot needs two feet or more")


@pytest.mark.parametrize(
    "edit, field, words",
    [
        (lambda d: d["links"][0].__setitem__("width", 1e308), "links[0].width", "beyond +-1000 m"),  # overflowed on main
        (lambda d: d["links"][0].__setitem__("density", 1e308), "links[0].density", "beyond +-1e+06 kg/m^3"),  # hung on main
        (lambda d: d["links"][0].update(density=9e5, width=1.0, height=1.0), "links[0].density", "makes the link 2.7e+05 kg"),  # at its 30 cm upper bound
        (lambda d: d["payloads"][0].__setitem__("mass", 1e9), "payloads[0].mass", "beyond +-100000 kg"),
        (lambda d: d["parameters"]["link1_length"].update(upper=1e300), "parameters.link1_length.upper", "beyond +-1000 m"),
        (lambda d: d["task"]["targets"]["hand"][2].__setitem__(0, -1e10), "task.targets.hand[2][0]", "beyond +-1000 m"),
        (lambda d: d["links"][0]["joint"].__setitem__("upper_deg", 1e200), "links[0].joint.upper_deg", "beyond +-1e+20 deg"),
        (lambda d: d["links"][0]["joint"].__setitem__("rpy_deg", [0, 1e6, 0]), "links[0].joint.rpy_deg[1]", "beyond +-100000 deg"),
        (lambda d: d.__setitem__("gravity", [0, 0, -1e6]), "gravity[2]", "beyond +-10000 m/s^2"),
    ],
)
def test_absurd_magnitudes_are_errors(edit, field, words):
    one_line_error(lambda: parse(broken(edit)), field, words)


def _plan_file_spec(tmp_path, content: str | bytes, suffix: str = "yaml"):
    """The servo quadruped with its gait replaced by a plan file holding `content`."""
    data = copy.deepcopy(QUADRUPED)
    del data["task"]["gait"]
    data["task"]["plan_file"] = f"plan.{suffix}"
    (tmp_path / f"plan.{suffix}").write_bytes(content if isinstance(content, bytes) else content.encode())
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(data))
    return lambda: comorph.problem_from_spec(comorph.load_spec(tmp_path / "spec.yaml"))


FEET = {"lf_foot": [0.1, 0.05], "rf_foot": [0.1, -0.05], "lh_foot": [-0.1, 0.05], "rh_foot": [-0.1, -0.05]}
STANDING = {"base_position": [[0, 0, 0.2] for _ in range(13)], "feet": {f: [[x, y, 0.0] for _ in range(13)] for f, (x, y) in FEET.items()}, "contacts": {f: [1] * 13 for f in FEET}}


def _plan(edit) -> str:
    data = copy.deepcopy(STANDING)
    edit(data)
    return yaml.safe_dump(data)


@pytest.mark.parametrize(
    "content, suffix, words",
    [
        (_plan(lambda d: d.__setitem__("base_position", [[0, 0]] * 13)), "yaml", "plan.yaml: base_position has shape (13, 2), not (13, 3)"),
        (_plan(lambda d: d["base_position"].__setitem__(3, [0, "high", 0.2])), "yaml", "plan.yaml: base_position is not a table of numbers"),
        (_plan(lambda d: d["base_position"].__setitem__(3, [0, 0])), "yaml", "plan.yaml: base_position is not a table of numbers"),  # ragged
        (_plan(lambda d: d["feet"]["lf_foot"][4].__setitem__(2, float("nan"))), "yaml", "plan.yaml: feet.lf_foot[4][2] = nan is not a finite number"),
        (_plan(lambda d: d.pop("base_position")), "yaml", "plan.yaml: base_position is missing"),
        (_plan(lambda d: d.__setitem__("feet", [1, 2])), "yaml", "plan.yaml: feet is not a mapping of foot names"),
        (_plan(lambda d: d["contacts"].__setitem__("lf_foot", [1] * 12 + [2])), "yaml", "plan.yaml: contacts.lf_foot needs 13 entries of 0 or 1"),
        (_plan(lambda d: d["feet"].__setitem__("paw", d["feet"]["lf_foot"])), "yaml", "plan.yaml names a foot paw that is not an end effector"),
        ("- 1\n- 2\n", "yaml", "plan.yaml is not a mapping"),
        (b"base_position: \xff\n", "yaml", "is not UTF-8 text"),
        ("base_x,base_y\n0,0\n", "csv", "plan.csv has no column base_z"),
        ("base_x,base_y,base_z\n0,0,high\n", "csv", "plan.csv: row 1, column base_z is high, not a number"),
        ("base_x,base_y,base_z\n0,0\n", "csv", "plan.csv: row 1, column base_z is missing"),
        ("base_x,base_y,base_z\n0,0,inf\n", "csv", "plan.csv: row 1, column base_z is inf"),
        ("base_x,base_y,base_z\n0,0,0.2\n", "csv", "plan.csv: base_position has shape (1, 3), not (13, 3)"),
        (b"base_x,base_y,base_z\n0,0,\xff\n", "csv", "plan.csv is not UTF-8 text"),
    ],
)
def test_plan_file_contents_are_checked(tmp_path, content, suffix, words):
    # TypeError, ValueError and KeyError on main.
    one_line_error(_plan_file_spec(tmp_path, content, suffix), "task.plan_file", words)


def test_a_plan_file_for_a_fixed_base_is_refused(tmp_path):
    data = copy.deepcopy(BASE)
    data["task"]["plan_file"] = "plan.yaml"
    (tmp_path / "plan.yaml").write_text(yaml.safe_dump({"base_position": [[0, 0, 0]] * 7, "feet": {"hand": data["task"].pop("targets")["hand"]}}))
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(data))
    one_line_error(lambda: comorph.problem_from_spec(comorph.load_spec(tmp_path / "spec.yaml")), "task.plan_file", "this base is fixed")


@pytest.mark.parametrize("content", [b"name: \xff\n", None])
def test_cli_prints_input_that_is_not_utf8_or_holds_markup_in_one_line(tmp_path, content):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content if content is not None else yaml.safe_dump(broken(lambda d: d["links"][1].__setitem__("parent", "[/]"))).encode())
    run = subprocess.run([sys.executable, "-m", "comorph", "optimize", str(path), "--out", str(tmp_path / "run")], capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr, run.stderr[-2000:]
    lines = [line for line in run.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, run.stderr
    assert ("is not UTF-8" in lines[0]) if content else ("unknown link '[/]'" in lines[0])


def test_the_unedited_plan_file_of_those_tests_builds(tmp_path):
    """The plan file above is valid as written: each case fails only by its own edit."""
    problem = _plan_file_spec(tmp_path, _plan(lambda d: None))()
    assert problem.plan.frames == 13 and set(problem.plan.contact_names) == set(FEET)


# A numerical failure inside an iteration (a singular solve, a QP solver's error) is a failed
# step: it is halved like any other and never ends the run with a traceback.

DRIVER = importlib.import_module("comorph.solve.optimize")  # the module (comorph.solve.optimize is the function)


@pytest.fixture(scope="module")
def fourbar():
    problem = comorph.problem_from_spec(comorph.load_spec(comorph.examples.bundled_spec("fourbar_arm")))
    return problem, problem.initial_guess()


def _failing_first(function, error, calls: int = 1):
    """`function`, except that its first `calls` calls raise `error`."""
    count = {"n": 0}

    def wrapped(*args, **kwargs):
        count["n"] += 1
        if count["n"] <= calls:
            raise error
        return function(*args, **kwargs)

    return wrapped


@pytest.mark.parametrize("error", [np.linalg.LinAlgError("SVD did not converge"), RuntimeError("Factor is exactly singular"), FloatingPointError("overflow")])
def test_a_numerical_failure_in_the_retraction_retries_the_step(monkeypatch, fourbar, error):
    problem, x0 = fourbar
    monkeypatch.setattr(DRIVER, "retract", _failing_first(DRIVER.retract, error))
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(iterations=3))
    assert len(result.history) == 3  # the run went on
    first = result.history[0]
    # retried at the same share with the design 10x stiffer (optimize.STIFFNESS_FACTOR), which held
    assert first.fraction == 1.0 and "design changes 10x dearer in the step" in first.message, first.message
    # with the design fixed (motion mode) there is nothing to stiffen: the step is halved
    monkeypatch.setattr(DRIVER, "retract", _failing_first(DRIVER.retract, error))
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(mode=comorph.EditMode.MOTION, iterations=1))
    first = result.history[0]
    assert first.fraction < 1.0 and "retraction failed for larger steps" in first.message, first.message


def test_a_qp_solver_error_halves_the_step(monkeypatch, fourbar):
    from qpsolvers.exceptions import SolverError

    problem, x0 = fourbar
    options = comorph.OptimizeOptions(iterations=3, strategy=comorph.ForceStrategy.PAPER)
    monkeypatch.setattr(comorph.EditRequest, "solve", _failing_first(comorph.EditRequest.solve, SolverError("solver crashed")))
    result = comorph.optimize(problem, x0, options)
    assert len(result.history) == 3 and result.history[0].fraction < 1.0


def test_a_retraction_that_always_fails_ends_the_run_with_its_reason(monkeypatch, fourbar):
    problem, x0 = fourbar
    monkeypatch.setattr(DRIVER, "retract", _failing_first(DRIVER.retract, np.linalg.LinAlgError("SVD did not converge"), calls=10**6))
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(iterations=3))
    assert result.history == [] and result.stop_reason is comorph.StopReason.ERROR_THRESHOLD
    assert "the retraction failed (LinAlgError: SVD did not converge)" in result.message


def test_the_fourbar_arm_started_toward_its_upper_bounds_runs_past_the_singular_force_solve():
    # Issue 13's reproduction: on main the retraction's force solve raised LinAlgError ("SVD did
    # not converge") at iteration 175 and ended the run; now that step is halved and the run goes on.
    data = yaml.safe_load(comorph.examples.bundled_spec("fourbar_arm").read_text())
    for parameter in data["parameters"].values():
        parameter["value"] += 0.2 * (parameter["upper"] - parameter["value"])
    problem = comorph.problem_from_spec(comorph.parse_spec(data))
    x0 = problem.initial_guess()
    result = comorph.optimize(problem, x0, comorph.OptimizeOptions(iterations=200))
    assert len(result.history) > 175, (len(result.history), result.message)
    assert problem.peak_actuator_force(result.x) < problem.peak_actuator_force(x0)


def test_the_number_of_links_has_an_upper_bound():
    # Building grows faster than linearly in the links: 600 links took 80 s before the IK even began.
    def many_links(d):
        d["links"] += [{**copy.deepcopy(d["links"][-1]), "name": f"extra{k}", "parent": "link4" if k == 0 else f"extra{k - 1}", "joint": {**d["links"][-1]["joint"], "name": f"extra_joint{k}"}} for k in range(200)]

    one_line_error(lambda: parse(broken(many_links)), "links", "has 204 entries, more than 200")


def test_frames_closer_than_a_tenth_of_a_millisecond_are_refused():
    # A 1 us walk asks for accelerations of 1e12 m/s^2: the force QPs ran for minutes on main.
    data = copy.deepcopy(QUADRUPED)
    data["task"]["duration"] = 1e-6
    one_line_error(lambda: comorph.parse_spec(data), "task.duration", "puts the frames less than 0.1 ms apart")


@pytest.mark.parametrize("content, words", [(b"base: \xff\n", "is not UTF-8 text"), (b"base: " + b"[" * 100 + b"]" * 100, "nested more than 32 levels")])
def test_an_overlay_is_read_within_the_same_bounds_as_a_spec(tmp_path, content, words):
    from comorph.model.urdf_import import read_overlay

    (tmp_path / "overlay.yaml").write_bytes(content)
    one_line_error(lambda: read_overlay(tmp_path / "overlay.yaml"), str(tmp_path / "overlay.yaml"), words)


def test_joint_limits_of_a_urdf_joint_without_limits_pass():
    # URDF writers give such a joint +-1e16 rad (iris.urdf in example-robot-data).
    parse(broken(lambda d: d["links"][0]["joint"].update(lower_deg=-5.7295779513082323e17, upper_deg=5.7295779513082323e17)))


@pytest.mark.parametrize("value", ["9" * 100_000, "!!int x", "!!float x"])
def test_a_number_the_yaml_loader_cannot_read_is_refused(tmp_path, value):
    # ValueErrors inside the YAML loader: Python's int() refuses more than 4300 digits, and a tag
    # can force a type on text that has none.
    one_line_error(load_text(tmp_path, f"name: arm\nlinks: [{value}]\n"), str(tmp_path / "spec.yaml"), "holds a value that cannot be read")
