"""The 3-D scene of every bundled example against Pinocchio's kinematics, the viewer serving on
127.0.0.1 only, `comorph view` end to end, and the picture's four-bar bars and base body.
"""

import re
import signal
import socket
import subprocess
import sys
import urllib.request

import numpy as np
import pinocchio as pin
import psutil
import pytest
import yaml

import comorph
from comorph.examples import bundled_spec, bundled_specs
from comorph.record.run_record import RunRecorder
from comorph.spec import FourBarActuatorSpec, LinearActuatorSpec
from comorph.view.picture import DrawnPoint, best_projection, picture_figure, robot_geometry
from comorph.view.scene import build_scene, run_scenes
from comorph.view.viewer import HOST, Viewer, rod_pose
from conftest import FOURBAR_ARM, MANIPULATOR, MIXED_ARM, PRISMATIC_ARM, QUADRUPED_SERVO, examples_quick_first
from pinocchio_reference import floating_state, pinocchio_model

TOLERANCE = 1e-9


@pytest.fixture(scope="module", params=[*examples_quick_first(bundled_specs()), PRISMATIC_ARM])  # and prismatic joints, which slide their child
def example(request):
    problem = comorph.problem_from_spec(comorph.load_spec(request.param))
    x = problem.initial_guess()
    # A multi-task spec's scenes are per task (run_scenes); its last task is checked here, whose
    # layout indexes into the shared x (the single-task specs cover the others).
    problem = list(problem.task_problems.values())[-1]
    return problem, x, build_scene(problem, {"initial": x, "optimised": x})


def _value(value, design):
    return design[value] if isinstance(value, str) else float(value)


def _local_point(spec, design, link, anchor, offset):
    """A point in its link's frame, from the spec's numbers (not the model's expressions)."""
    point = np.array([_value(v, design) for v in offset])
    if anchor == "end" and link != spec.base.name:
        point[0] += _value(next(l for l in spec.links if l.name == link).length, design)
    return point


class _Placements:
    """Pinocchio's world placement of every link (and of a floating base) at one pose."""

    def __init__(self, robot, q, design_vector):
        model = pinocchio_model(robot, design_vector)
        data = model.createData()
        q_pin = floating_state(q, np.zeros_like(q), np.zeros_like(q))[0] if robot.floating else q
        pin.forwardKinematics(model, data, q_pin)
        first = 2 if robot.floating else 1
        self.links = {name: data.oMi[first + i] for i, name in enumerate(robot.link_names)}
        self.base = data.oMi[1] if robot.floating else pin.SE3.Identity()
        self.base_name = robot.spec.base.name

    def __call__(self, link):
        return self.base if link == self.base_name else self.links[link]

    def world(self, spec, design, point):
        return self(point.link).act(_local_point(spec, design, point.link, point.anchor, point.offset))


def _frames(problem, x):
    design = dict(zip(problem.robot.parameter_names, problem.layout.design(x)))
    for i, q in enumerate(problem.layout.q(x)):
        yield i, q, design, _Placements(problem.robot, q, problem.layout.design(x))


def test_a_box_per_link_and_one_for_a_floating_base_where_pinocchio_puts_them(example):
    problem, x, scene = example
    spec, robot = problem.robot.spec, problem.robot
    for i, _q, design, placements in _frames(problem, x):
        primitives = scene.motions[0].frames[i]
        expected = ([f"base:{spec.base.name}"] if robot.floating else []) + [f"link:{name}" for name in robot.link_names]
        assert [b.name for b in primitives.boxes] == expected
        for box in primitives.boxes:
            kind, name = box.name.split(":")
            if kind == "base":
                placement, size, centre = placements.base, [spec.base.length, spec.base.width, spec.base.height], np.zeros(3)
            else:
                link = next(l for l in spec.links if l.name == name)
                length = _value(link.length, design)
                placement, size, centre = placements(name), [length, link.width, link.height], np.array([length / 2, 0, 0])
            assert np.allclose(box.rotation, placement.rotation, atol=TOLERANCE), box.name
            assert np.allclose(box.centre, placement.act(centre), atol=TOLERANCE), box.name
            assert np.allclose(box.size, size, atol=0), box.name


def test_linear_actuators_run_between_their_attachment_points(example):
    problem, x, scene = example
    spec = problem.robot.spec
    linear = [a for a in spec.actuators if isinstance(a, LinearActuatorSpec)]
    lengths = problem.stroke.values(x)[problem.transcription.node_of_frame]  # the scene draws the frames
    for i, _q, design, placements in _frames(problem, x):
        primitives = scene.motions[0].frames[i]
        rods = primitives.of_kind("actuator")
        assert [r.name for r in rods] == [f"actuator:{a.name}" for a in linear]
        for k, (rod, act) in enumerate(zip(rods, linear)):
            assert np.allclose(rod.start, placements.world(spec, design, act.attach_from), atol=TOLERANCE)
            assert np.allclose(rod.end, placements.world(spec, design, act.attach_to), atol=TOLERANCE)
            assert rod.length == pytest.approx(lengths[i, k], abs=TOLERANCE)
            # Each end's horn runs from the link's axis (local y = z = 0) to the attachment point.
            horns = [h for h in primitives.of_kind("horn") if h.name == f"horn:{act.name}"]
            for horn, point in zip(horns, (act.attach_from, act.attach_to), strict=True):
                local = placements(point.link).actInv(horn.start)
                assert np.allclose(local[1:], 0, atol=TOLERANCE)
                assert np.allclose(horn.end, placements.world(spec, design, point), atol=TOLERANCE)


def test_every_actuator_has_a_servo_or_an_actuator_rod_coloured_by_its_load(example):
    problem, x, scene = example
    robot = problem.robot
    every_node = np.abs(problem.layout.tau(x))
    tau = every_node[problem.transcription.node_of_frame]  # the frames drawn; the scale is the peak over every node
    motion = scene.motions[0]
    loads = []
    for i, _q, design, placements in _frames(problem, x):
        primitives = motion.frames[i]
        driven = {r.name.split(":", 1)[1]: r for r in primitives.of_kind("actuator") + primitives.of_kind("servo")}
        assert sorted(driven) == sorted(robot.actuator_names)
        for k, act in enumerate(robot.spec.actuators):
            rod = driven[act.name]
            assert rod.load == pytest.approx(tau[i, k] / every_node.max(), abs=1e-12)
            loads.append(rod.load)
            if rod.name.startswith("servo:"):  # along the joint's axis, at the joint or the four-bar's servo
                axis = placements(next(l.name for l in robot.spec.links if l.joint.name == act.joint)).rotation @ robot.joint_axis[robot.joint_names.index(act.joint)]
                direction = (rod.end - rod.start) / rod.length
                assert abs(direction @ axis) == pytest.approx(1.0, abs=TOLERANCE)
                if isinstance(act, FourBarActuatorSpec):
                    centre = placements.world(robot.spec, design, act.servo)
                else:
                    centre = placements(next(l.name for l in robot.spec.links if l.joint.name == act.joint)).translation
                assert np.allclose((rod.start + rod.end) / 2, centre, atol=TOLERANCE)
        assert motion.frame_peaks[i] == (tau[i].max(), robot.actuator_names[int(tau[i].argmax())])
    assert max(loads) == pytest.approx(tau.max() / every_node.max(), abs=1e-12)  # the peak actuator at the peak frame is the darkest (1 when the peak falls on a frame)
    # The motion's peak is over every node (collocation points too), where the frames' peak may not be.
    assert motion.peak == every_node.max() and motion.peak_actuator == robot.actuator_names[int(np.unravel_index(every_node.argmax(), every_node.shape)[1])]


def test_contact_arrows_only_at_stance_feet(example):
    problem, x, scene = example
    robot, plan = problem.robot, problem.plan
    frame_nodes = problem.transcription.node_of_frame  # forces are per node; the scene shows the frames
    forces = problem.layout.contact_forces(x)[frame_nodes]
    stance = problem.layout.stance[frame_nodes]
    for i, q in enumerate(problem.layout.q(x)):
        feet = robot.end_effector_positions(q, problem.layout.design(x)).full().reshape(-1, 3)
        arrows = scene.motions[0].frames[i].arrows
        assert [a.name for a in arrows] == [f"contact:{name}" for c, name in enumerate(plan.contact_names) if stance[i, c]]
        for arrow in arrows:
            c = plan.contact_names.index(arrow.name.split(":")[1])
            assert np.allclose(arrow.start, feet[robot.end_effector_names.index(plan.contact_names[c])], atol=TOLERANCE)
            assert np.array_equal(arrow.force, forces[i, c])
            assert np.allclose(arrow.end - arrow.start, scene.force_scale * forces[i, c], atol=TOLERANCE)
    if robot.floating:  # the walks swing one foot at a time, so some frames have fewer arrows
        assert scene.force_scale > 0 and (~stance).any() and stance.any(axis=1).all()
    else:
        assert scene.force_scale == 0 and not any(f.arrows for f in scene.motions[0].frames)


def test_targets_are_the_scaled_plan(example):
    problem, x, scene = example
    kappa = problem.layout.kappa(x)
    for k, name in enumerate(scene.motions[0].target_names):
        assert np.allclose(scene.motions[0].targets[:, k], problem.plan.targets[name] * kappa, atol=0)
    assert scene.motions[0].target_names == list(problem.plan.targets)


def test_the_designs_stand_side_by_side_without_overlapping(example):
    problem, _, scene = example
    side = scene.offsets[1] / np.linalg.norm(scene.offsets[1])
    assert abs(side @ scene.up) < TOLERANCE
    swept = [np.concatenate([f.points() for f in m.frames]) + o for m, o in zip(scene.motions, scene.offsets)]
    assert (swept[0] @ side).max() < (swept[1] @ side).min()
    if problem.robot.floating:  # one after the other along its travel: the horizontal axis its motion spans most
        assert np.allclose(np.abs(side), [0, 1, 0], atol=TOLERANCE) or np.allclose(np.abs(side), [1, 0, 0], atol=TOLERANCE)
        other = np.array([1.0, 1.0, 0.0]) - np.abs(side)
        assert np.ptp(swept[0] @ side) >= np.ptp(swept[0] @ other)
    elif all(np.allclose(np.abs(axis), [0, 1, 0]) for axis in problem.robot.joint_axis):  # in the plane of an x-z arm, so both are seen face on
        assert np.allclose(side, [1, 0, 0], atol=TOLERANCE)
    else:  # a spatial arm (the prismatic test arm): normal to its dominant joint axis, horizontal
        assert problem.robot.spec.name == "prismatic_arm"
    # The camera looks across the row (from the side of a legged robot, face on at an arm), from a
    # little above, at the middle of everything drawn.
    view = scene.camera_position - scene.camera_look_at
    assert abs(view @ side) < 1e-9 * np.linalg.norm(view)
    assert 0.0 < view @ scene.up < 0.5 * np.linalg.norm(view)


def test_one_colour_scale_for_every_design_shown():
    """A design with half the forces of the other is drawn half as dark, not dark red at its own peak."""
    problem = comorph.problem_from_spec(comorph.load_spec(MANIPULATOR))
    x = problem.initial_guess()
    doubled = x.copy()
    doubled[problem.layout.tau_index.ravel()] *= 2.0
    scene = build_scene(problem, {"initial": doubled, "optimised": x})
    peak = np.abs(problem.layout.tau(doubled)).max()
    assert [m.load_scale for m in scene.motions] == [peak, peak]
    tau = np.abs(problem.layout.tau(x))[problem.transcription.node_of_frame]  # the frames drawn
    for motion, factor in zip(scene.motions, (2.0, 1.0)):
        for i, frame in enumerate(motion.frames):
            loads = {r.name.split(":", 1)[1]: r.load for r in frame.of_kind("actuator")}
            assert [loads[name] for name in problem.robot.actuator_names] == pytest.approx(factor * tau[i] / peak, abs=1e-12)
    assert max(r.load for f in scene.motions[1].frames for r in f.of_kind("actuator")) == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("spec_path", [FOURBAR_ARM, MIXED_ARM], ids=["fourbar_arm", "mixed_arm"])
def test_fourbar_bars_close_the_loop(spec_path):
    problem = comorph.problem_from_spec(comorph.load_spec(spec_path))
    x = problem.initial_guess()
    scene = build_scene(problem, {"initial": x})
    spec, robot = problem.robot.spec, problem.robot
    fourbars = [a for a in spec.actuators if isinstance(a, FourBarActuatorSpec)]
    assert fourbars
    for i, _q, design, placements in _frames(problem, x):
        primitives = scene.motions[0].frames[i]
        for act in fourbars:
            crank, coupler, rocker = (next(r for r in primitives.rods if r.name == f"{kind}:{act.name}") for kind in ("crank", "coupler", "rocker"))
            child = next(l for l in spec.links if l.joint.name == act.joint)
            servo = placements.world(spec, design, act.servo)  # on the parent link
            rocker_point = placements(child.name).act(_local_point(spec, design, child.name, act.rocker.anchor, act.rocker.offset))
            assert np.allclose(crank.start, servo, atol=TOLERANCE) and np.array_equal(crank.end, coupler.start)
            assert np.allclose(coupler.end, rocker_point, atol=TOLERANCE) and np.array_equal(rocker.end, coupler.end)
            assert np.allclose(rocker.start, placements(child.name).translation, atol=TOLERANCE)
            # The bars have their design lengths in the plane normal to the joint axis: the loop closes.
            axis = placements(child.name).rotation @ robot.joint_axis[robot.joint_names.index(act.joint)]
            for bar, length in ((crank, act.crank_length), (coupler, act.coupler_length)):
                along = bar.end - bar.start
                assert np.linalg.norm(along - (along @ axis) * axis) == pytest.approx(_value(length, design), abs=TOLERANCE)


def test_rod_pose_turns_the_cylinder_axis_onto_the_rod():
    rng = np.random.default_rng(0)
    straight = [(np.zeros(3), np.array([0.0, 0.0, s])) for s in (-2.0, 2.0)]  # along -z (the half turn) and +z
    for start, end in straight + [(rng.normal(size=3), rng.normal(size=3)) for _ in range(20)]:
        wxyz, centre, length = rod_pose(start, end)
        assert np.linalg.norm(wxyz) == pytest.approx(1.0)
        w, v = wxyz[0], wxyz[1:]
        z = np.array([0.0, 0.0, 1.0])
        turned = z + 2 * w * np.cross(v, z) + 2 * np.cross(v, np.cross(v, z))  # quaternion rotation of z
        assert np.allclose(turned * length, end - start, atol=1e-12) and np.allclose(centre, (start + end) / 2)


# ---- the viewer ---------------------------------------------------------------------------


def _local_addresses():
    """Every IPv4 address of this machine other than 127.0.0.1 (127.0.0.2 is loopback on Linux)."""
    addresses = {a.address for entries in psutil.net_if_addrs().values() for a in entries if a.family == socket.AF_INET}
    if sys.platform.startswith("linux"):
        addresses.add("127.0.0.2")
    return sorted(addresses - {"127.0.0.1"})


def _refused(host, port):
    try:
        with socket.create_connection((host, port), timeout=2):
            return False
    except OSError:
        return True


def _listening_addresses(port, process=None):
    connections = (process or psutil.Process()).net_connections(kind="inet")
    return {c.laddr.ip for c in connections if c.status == psutil.CONN_LISTEN and c.laddr.port == port}


def test_viewer_serves_on_127_0_0_1_only_and_moves_the_robot_with_the_slider():
    problem = comorph.problem_from_spec(comorph.load_spec(QUADRUPED_SERVO))
    x = problem.initial_guess()
    scene = build_scene(problem, {"initial": x, "optimised": x})
    viewer = Viewer({"walk": scene}, port=0)  # any free port
    try:
        port = viewer.server.get_port()
        assert viewer.url == f"http://127.0.0.1:{port}" and HOST == "127.0.0.1"
        with urllib.request.urlopen(viewer.url, timeout=10) as response:
            assert response.status == 200 and b"<html" in response.read().lower()
        assert _listening_addresses(port) == {"127.0.0.1"}
        others = _local_addresses()
        assert others  # at least 127.0.0.2 on Linux, or the machine's network address
        for address in others:
            assert _refused(address, port), address
        # The slider moves every node to the scene's pose of that frame.
        viewer.slider.value = 5
        for nodes, motion, offset in zip(viewer.nodes["walk"], scene.motions, scene.offsets):
            frame = motion.frames[5]
            assert np.allclose(nodes.frame.position, offset)
            for node, box in zip(nodes.boxes, frame.boxes, strict=True):
                assert np.allclose(node.position, box.centre) and np.allclose(node.dimensions, box.size)
            for node, rod in zip(nodes.rods, frame.rods, strict=True):
                assert np.allclose(node.position, (rod.start + rod.end) / 2) and node.height == pytest.approx(rod.length)
            shown = {a.name for a in frame.arrows}
            assert {name for name, node in nodes.arrows.items() if node.visible} == shown and len(shown) < len(nodes.arrows)
            for arrow in frame.arrows:
                assert np.allclose(nodes.arrows[arrow.name].points[0], [arrow.start, arrow.end], atol=1e-6)
        assert "frame 5" in viewer.status.content and scene.motions[0].peak_text(5) in viewer.status.content
    finally:
        viewer.stop()
    assert _refused("127.0.0.1", port)


@pytest.fixture(scope="module")
def manipulator_run(tmp_path_factory):
    directory = tmp_path_factory.mktemp("view") / "run"
    spec = comorph.load_spec(MANIPULATOR)
    problem = comorph.problem_from_spec(spec)
    options = comorph.OptimizeOptions(iterations=2)
    x0 = problem.initial_guess()
    recorder = RunRecorder(directory, spec, problem, options, x0)
    recorder.finish(comorph.optimize(problem, x0, options, on_iteration=recorder.record_iteration))
    return directory


def test_run_scenes_show_the_recorded_initial_and_final_points(manipulator_run):
    scenes = run_scenes(manipulator_run)
    assert list(scenes) == ["task"]
    scene = scenes["task"]
    assert [m.label for m in scene.motions] == ["initial", "optimised"]
    result = comorph.record.run_record.load_run(manipulator_run)
    for motion, key in zip(scene.motions, ("initial", "final")):
        assert motion.peak == result[key]["peak_actuator_force"] and motion.peak_frame == result[key]["peak_frame"]
        lengths = np.array(result[key]["actuator_lengths"])
        for frame, row in zip(motion.frames, lengths):
            assert np.allclose([r.length for r in frame.of_kind("actuator")], row, atol=TOLERANCE)


@pytest.mark.slow
def test_cli_view_serves_until_interrupted(manipulator_run):
    # SIGINT as a terminal's Ctrl-C gives it (a background job of a script inherits it ignored).
    process = subprocess.Popen(
        [sys.executable, "-m", "comorph", "view", str(manipulator_run), "--no-open", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        url = None
        for line in process.stdout:
            match = re.search(r"viewer: (http://\S+)", line)
            if match:
                url = match.group(1)
                break
        assert url is not None and url.startswith("http://127.0.0.1:"), process.stderr.read() if process.poll() is not None else url
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
        assert _listening_addresses(int(url.rsplit(":", 1)[1]), psutil.Process(process.pid)) == {"127.0.0.1"}
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=30) == 0
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_cli_view_of_a_missing_run_is_one_line(tmp_path):
    failed = subprocess.run([sys.executable, "-m", "comorph", "view", str(tmp_path / "nothing"), "--no-open"], capture_output=True, text=True, timeout=60, check=False)
    assert failed.returncode == 2 and failed.stderr.startswith("error:") and len(failed.stderr.strip().splitlines()) == 1, failed.stderr


# ---- the picture's four-bar bars and base body --------------------------------------------


def _picture(spec_path):
    problem = comorph.problem_from_spec(comorph.load_spec(spec_path))
    x = problem.initial_guess()
    q, design = problem.layout.q(x), problem.layout.design(x)
    frame = 2
    figure = picture_figure(problem.robot, problem.plan.targets, [DrawnPoint("a", q, design), DrawnPoint("b", q, design)], frame, problem.plan.times)
    geometry = robot_geometry(problem.robot, q[frame], design)
    return problem, figure, geometry, best_projection(geometry, problem.robot.gravity)


def test_picture_draws_the_fourbar_bars():
    _, figure, geometry, projection = _picture(bundled_spec("fourbar_arm"))
    assert [b.name for b in geometry.bars] == ["crank:shoulder_servo", "coupler:shoulder_servo", "rocker:shoulder_servo"]
    for axes in figure.axes:
        drawn = {}
        for line in axes.get_lines():
            drawn.setdefault(line.get_gid(), []).append(line.get_xydata())
        for bar in geometry.bars:
            assert len(drawn[bar.name]) == 1 and np.allclose(drawn[bar.name][0], projection(np.stack([bar.start, bar.end])), atol=1e-12)
        assert np.allclose(drawn["servo:shoulder_servo"][0], projection(geometry.bars[0].start)[None], atol=1e-12)
        assert not any(p.get_gid() and p.get_gid().startswith("base:") for p in axes.patches)  # a fixed base has no body


def test_picture_draws_the_floating_base_body():
    problem, figure, geometry, projection = _picture(QUADRUPED_SERVO)
    assert geometry.base_box is not None and geometry.base_box.name == "base:body" and not geometry.bars
    for axes in figure.axes:
        bodies = [p for p in axes.patches if p.get_gid() == "base:body"]
        assert len(bodies) == 1
        corners = projection(geometry.base_box.corners())
        drawn = bodies[0].get_xy()
        # The drawn outline is the projected box: its vertices are corners, and it spans all of them.
        assert all(np.min(np.linalg.norm(corners - v, axis=1)) < 1e-12 for v in drawn)
        assert np.allclose(drawn.min(axis=0), corners.min(axis=0)) and np.allclose(drawn.max(axis=0), corners.max(axis=0))
        assert len([p for p in axes.patches if (p.get_gid() or "").startswith("box:")]) == len(problem.robot.link_names)


def test_a_multi_task_run_gets_a_scene_per_task_and_a_task_menu(tmp_path):
    """One design, two plans (the large quadruped's slow and fast walks): each task is its own
    scene of the shared x, and the viewer's menu switches between them."""
    data = yaml.safe_load(bundled_spec("quadruped_linear", "slow.yaml").read_text())
    data.pop("task")
    data["tasks"] = {name: {"spec": str(bundled_spec("quadruped_linear", f"{name}.yaml"))} for name in ("slow", "fast")}
    (tmp_path / "both.yaml").write_text(yaml.safe_dump(data))
    spec = comorph.load_spec(tmp_path / "both.yaml")
    problem = comorph.problem_from_spec(spec)
    x0 = problem.initial_guess()
    RunRecorder(tmp_path / "run", spec, problem, comorph.OptimizeOptions(iterations=0), x0)  # records x0 as initial and final
    scenes = run_scenes(tmp_path / "run")
    assert sorted(scenes) == ["fast", "slow"]
    for name, scene in scenes.items():
        task = problem.task_problems[name]
        assert len(scene.motions[0].frames) == task.plan.frames
        assert scene.motions[0].peak == np.abs(task.layout.tau(x0)).max()
        q = task.layout.q(x0)[4]
        feet = task.robot.end_effector_positions(q, task.layout.design(x0)).full().reshape(-1, 3)
        assert np.allclose([m.position for m in scene.motions[0].frames[4].of_kind("end_effector")], feet, atol=TOLERANCE)
    viewer = Viewer(scenes, port=0)
    try:
        first, other = list(scenes)
        assert viewer.roots[first].visible and not viewer.roots[other].visible
        viewer.slider.value = 3
        viewer.task_choice.value = other
        assert viewer.roots[other].visible and not viewer.roots[first].visible and viewer.slider.value == 0
        assert other in viewer.header.content
        box = scenes[other].motions[1].frames[0].boxes[0]
        assert np.allclose(viewer.nodes[other][1].boxes[0].position, box.centre)
    finally:
        viewer.stop()
