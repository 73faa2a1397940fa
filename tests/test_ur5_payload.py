"""The UR5 example (examples/ur5_payload): its URDF (example-robot-data's, copied unchanged) imports
with the URDF's velocity and effort limits, and a short co-design run of it, 3 kg at the flange,
holds in physics: every joint within its URDF speed limit, the replay standing, the replayed peak
within 15 % of the predicted one and below the initial design's."""

import json
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import numpy as np
import pytest

import comorph
from comorph.model.robot import build_robot

UR5 = Path(__file__).parents[1] / "examples" / "ur5_payload" / "ur5"  # not a spec folder: bundled_specs() skips it


def comorph_cli(*args, cwd=None):
    run = subprocess.run([sys.executable, "-m", "comorph", *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert run.returncode == 0, run.stderr
    return run.stdout


def test_the_bundled_urdf_is_example_robot_datas_unchanged():
    try:
        robots = Path(distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data/robots"))
    except PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    assert (UR5 / "ur5_robot.urdf").read_bytes() == (robots / "ur_description" / "urdf" / "ur5_robot.urdf").read_bytes()


@pytest.fixture(scope="module")
def ur5_spec(tmp_path_factory):
    path = tmp_path_factory.mktemp("ur5") / "ur5.yaml"
    comorph_cli("import-urdf", UR5 / "ur5_robot.urdf", UR5 / "overlay.yaml", "--out", path)
    return path


def test_the_ur5_imports_with_its_urdf_limits_and_the_payload(ur5_spec):
    robot = build_robot(comorph.load_spec(ur5_spec))
    # <limit velocity>: 3.15 rad/s on the shoulder and elbow, 3.2 on the wrists; <limit effort>: 150 and 28 N m.
    assert np.allclose(robot.joint_velocity_limit, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
    assert np.allclose(robot.torque_limit, [150, 150, 150, 28, 28, 28])
    spec = comorph.load_spec(ur5_spec)
    assert {name: (p.value, p.lower, p.upper) for name, p in spec.parameters.items()} == {"upper_arm_length": (0.425, 0.34, 0.51), "forearm_length": (0.39225, 0.3138, 0.4707)}
    assert [(p.name, p.mass) for p in spec.payloads] == [("object", 3.0)]
    assert spec.task.transcription is comorph.Transcription.HERMITE


@pytest.mark.slow
def test_a_short_ur5_co_design_holds_in_physics(ur5_spec, tmp_path):
    out = tmp_path / "run"
    comorph_cli("optimize", ur5_spec, "--iterations", 40, "--no-report", "--out", out)
    verification = json.loads((out / "verification.json").read_text())
    initial, final = verification["points"]["initial"], verification["points"]["final"]
    assert verification["holds"] and initial["holds"] and final["holds"], final["checks"]
    for point in (initial, final):
        assert point["fastest_joint_ratio"] <= 1.0 and not point["replay_fell"] and point["worst_violation"] is None
        assert abs(point["replay_peak"] - point["predicted_peak"]) <= 0.15 * point["predicted_peak"]
        assert abs(point["dense_peak"] - point["predicted_peak"]) <= 0.05 * point["predicted_peak"]
    assert final["predicted_peak"] < 0.9 * initial["predicted_peak"]
    assert final["replay_peak"] < initial["replay_peak"]
