"""Bad input gives one line naming the field and the fix; implausible magnitudes warn."""

import copy
import subprocess
import sys
import warnings

import pytest
import yaml

import comorph
from comorph import SpecError, SpecWarning, TaskError
from conftest import MANIPULATOR

BASE = yaml.safe_load(MANIPULATOR.read_text())


def broken(edit):
    data = copy.deepcopy(BASE)
    edit(data)
    return data


def parse(data):
    return comorph.parse_spec(data)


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
