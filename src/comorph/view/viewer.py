"""The interactive 3-D viewer: draws scenes (view/scene.py) with viser, in the browser.

All geometry comes from the scene; this layer only turns primitives into viser nodes and moves
them when the frame changes (a time slider, play/pause). The server listens on 127.0.0.1 only,
so nothing outside this machine can reach it, and answers only pages of its own origin
(view/local_origin.py), so no other web page in the browser can either.
"""

from __future__ import annotations

import threading
import time
import webbrowser
from collections.abc import Callable

import numpy as np
import viser
import viser.transforms as vtf
from matplotlib import colormaps

from comorph.export.visuals import mesh_triangles
from comorph.solve.options import effort_text
from comorph.view.local_origin import HOST, loopback_viser_server
from comorph.view.scene import MotionScene, Scene

_DESIGN_COLOURS = [(214, 39, 40), (31, 119, 180), (255, 127, 14), (44, 160, 44)]  # as in the picture
_GREY = (90, 90, 90)
_COLOURS = {"joint": (245, 245, 245), "payload": (148, 103, 189), "end_effector": (214, 39, 40)}
_LOAD_MAP = colormaps["YlOrRd"]


def load_colour(load: float | None) -> tuple[int, int, int]:
    """Pale yellow at no force to dark red at the motion's peak."""
    if load is None:
        return _GREY
    r, g, b, _ = _LOAD_MAP(0.15 + 0.85 * float(np.clip(load, 0.0, 1.0)))
    return int(255 * r), int(255 * g), int(255 * b)


def rod_pose(start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(wxyz, centre, length) of a viser cylinder (axis along its local z, centred) from start to end:
    the shortest turn of z onto the rod (its roll does not show on a cylinder), in closed form
    because the editor poses every rod after every step."""
    direction = end - start
    length = float(np.linalg.norm(direction))
    d = direction / length if length > 0 else np.array([0.0, 0.0, 1.0])
    if d[2] < -1.0 + 1e-12:  # straight down: half a turn about x
        return np.array([0.0, 1.0, 0.0, 0.0]), (start + end) / 2, length
    # q = (1 + z.d, z x d) normalised, with z x d = (-d_y, d_x, 0).
    wxyz = np.array([1.0 + d[2], -d[1], d[0], 0.0])
    return wxyz / np.linalg.norm(wxyz), (start + end) / 2, length


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    return vtf.SO3.from_matrix(rotation).wxyz


class _MotionNodes:
    """The viser nodes of one motion, under a frame translated by the motion's offset; `opacity`
    fades the whole motion (the editor's ghost of the starting design)."""

    def __init__(self, server: viser.ViserServer, root: str, motion: MotionScene, offset: np.ndarray, colour: tuple[int, int, int], thickness: float, up: np.ndarray, opacity: float = 1.0):
        self.motion = motion
        self.up, self.thickness = up, thickness
        faded = None if opacity >= 1.0 else opacity
        scene = server.scene
        self.frame = scene.add_frame(root, show_axes=False, position=offset)
        first = motion.frames[0]
        self.boxes = [
            scene.add_box(f"{root}/box{k}", color=colour if b.name.startswith("link:") else tuple(c // 2 for c in colour), dimensions=b.size, opacity=0.55 * opacity)
            for k, b in enumerate(first.boxes)
        ]
        # A link's visual meshes (an imported URDF's) draw it instead of its box; a mesh no reader takes keeps the box.
        self.meshes = []
        for k, m in enumerate(first.meshes):
            triangles = mesh_triangles(m.file)
            if triangles is not None:
                self.meshes.append((k, scene.add_mesh_simple(f"{root}/mesh{k}", triangles[0] * m.scale, triangles[1], color=colour, opacity=0.8 * opacity)))
        drawn = {first.meshes[k].name.split(":", 1)[1] for k, _ in self.meshes}
        for node, box in zip(self.boxes, first.boxes):
            node.visible = box.name.split(":", 1)[1] not in drawn
        self.rods = [scene.add_cylinder(f"{root}/rod{k}", radius=r.radius, height=max(r.length, 1e-9), color=load_colour(r.load), opacity=faded) for k, r in enumerate(first.rods)]
        self.markers = [scene.add_icosphere(f"{root}/marker{k}", radius=m.radius, color=_COLOURS.get(m.name.split(":")[0], _GREY), opacity=faded) for k, m in enumerate(first.markers)]
        # One arrow node per foot, hidden while the foot swings.
        feet = sorted({a.name for f in motion.frames for a in f.arrows})
        self.arrows = {
            name: scene.add_arrows(f"{root}/{name.replace(':', '_')}", np.zeros((1, 2, 3)), (44, 160, 44), shaft_radius=0.15 * thickness, head_radius=0.35 * thickness, head_length=0.8 * thickness)
            for name in feet
        }
        if motion.targets.size:
            self.target_path = scene.add_point_cloud(f"{root}/target_path", motion.targets.reshape(-1, 3), (170, 170, 170), point_size=0.4 * thickness, point_shape="circle")
            self.targets = scene.add_point_cloud(f"{root}/targets", motion.targets[0], (20, 20, 20), point_size=0.9 * thickness, point_shape="diamond")
        else:
            self.targets = None
        self.title = scene.add_label(f"{root}/title", self._title_text(), position=self._title_position(), anchor="bottom-center")

    def _title_text(self) -> str:
        # Short, on two lines: a label as wide as the robot would run into its neighbour's (the
        # panel gives the peak's actuator and frame).
        motion = self.motion
        return f"{motion.label}\npeak {effort_text(motion.peak, motion.units[motion.peak_actuator])}"

    def _title_position(self) -> np.ndarray:
        """Above the middle of everything the motion sweeps."""
        points = np.concatenate([f.points() for f in self.motion.frames])
        middle = (points.min(axis=0) + points.max(axis=0)) / 2
        top = (points @ self.up).max() + 2 * self.thickness
        return middle + (top - middle @ self.up) * self.up

    def replace(self, motion: MotionScene) -> None:
        """Draw another motion of the same robot and plan (the editor's point after a step); the
        next show() poses it."""
        self.motion = motion
        for node, box in zip(self.boxes, motion.frames[0].boxes):  # a link's length is part of the design
            node.dimensions = box.size
        self.title.text, self.title.position = self._title_text(), self._title_position()
        if self.targets is not None:
            self.target_path.points = motion.targets.reshape(-1, 3)

    def show(self, frame: int, arrows_visible: bool) -> None:
        primitives = self.motion.frames[frame]
        for node, box in zip(self.boxes, primitives.boxes):
            node.position, node.wxyz = box.centre, _wxyz(box.rotation)
        for k, node in self.meshes:
            node.position, node.wxyz = primitives.meshes[k].position, _wxyz(primitives.meshes[k].rotation)
        for node, rod in zip(self.rods, primitives.rods):
            wxyz, centre, length = rod_pose(rod.start, rod.end)
            node.wxyz, node.position, node.height = wxyz, centre, max(length, 1e-9)
            node.color = load_colour(rod.load)
        for node, marker in zip(self.markers, primitives.markers):
            node.position = marker.position
        shown = {a.name: a for a in primitives.arrows}
        for name, node in self.arrows.items():
            if name in shown:
                node.points = np.stack([shown[name].start, shown[name].end])[None]
            node.visible = arrows_visible and name in shown
        if self.targets is not None:
            self.targets.points = self.motion.targets[frame]


class Viewer:
    """A viser server showing scenes (one per task), with a time slider and play/pause."""

    def __init__(self, scenes: dict[str, Scene], port: int = 8080, host: str = HOST, opacities: list[float] | None = None):
        """`opacities`: per motion of a scene (default all opaque); `host`: see loopback_viser_server."""
        self.scenes = scenes
        self.server = loopback_viser_server(port, host=host, label="comorph", verbose=False)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._playing = False
        scene = next(iter(scenes.values()))
        self.server.scene.set_up_direction(tuple(scene.up))
        self.server.initial_camera.position = scene.camera_position
        self.server.initial_camera.look_at = scene.camera_look_at
        self.nodes: dict[str, list[_MotionNodes]] = {}
        self.roots = {}
        for task, s in scenes.items():
            self.roots[task] = self.server.scene.add_frame(f"/{task}", show_axes=False, visible=task == next(iter(scenes)))
            self.nodes[task] = [
                _MotionNodes(self.server, f"/{task}/{m.label}", m, o, _DESIGN_COLOURS[k % len(_DESIGN_COLOURS)], s.thickness, s.up, 1.0 if opacities is None else opacities[k])
                for k, (m, o) in enumerate(zip(s.motions, s.offsets))
            ]
        if np.allclose(scene.up, [0.0, 0.0, 1.0]):  # the ground, for robots with z up
            span = 2.0 * float(np.linalg.norm(scene.camera_position - scene.camera_look_at))
            cell = float(10.0 ** np.floor(np.log10(span / 10)))
            self.server.scene.add_grid("/ground", width=span, height=span, cell_size=cell, section_size=10 * cell, position=(scene.camera_look_at[0], scene.camera_look_at[1], 0.0))
        self.task = next(iter(scenes))
        self._build_gui()
        self.show_frame(0)
        self._player = threading.Thread(target=self._play_loop, daemon=True)
        self._player.start()

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    @property
    def scene(self) -> Scene:
        return self.scenes[self.task]

    def _build_gui(self) -> None:
        gui = self.server.gui
        self.header = gui.add_markdown(self._header_text())
        if len(self.scenes) > 1:
            self.task_choice = gui.add_dropdown("task", tuple(self.scenes), initial_value=self.task)
            self.task_choice.on_update(lambda _: self._switch_task(self.task_choice.value))
        frames = len(self.scene.motions[0].frames)
        self.slider = gui.add_slider("frame", min=0, max=frames - 1, step=1, initial_value=0)
        self.slider.on_update(lambda _: self.show_frame(int(self.slider.value)))
        self.play_button = gui.add_button("Play")
        self.play_button.on_click(lambda _: self.set_playing(not self._playing))
        self.speed = gui.add_slider("speed (x real time)", min=0.1, max=2.0, step=0.1, initial_value=1.0)
        self.show_forces = gui.add_checkbox("contact forces", initial_value=True)
        self.show_forces.on_update(lambda _: self.show_frame(int(self.slider.value)))
        self.status = gui.add_markdown("")

    def _header_text(self) -> str:
        return f"**{self.scene.name}**: {', '.join(m.label for m in self.scene.motions)}, left to right"

    def _switch_task(self, task: str) -> None:
        with self._lock:
            for name, root in self.roots.items():
                root.visible = name == task
            self.task = task
        self.header.content = self._header_text()
        self.slider.max = len(self.scene.motions[0].frames) - 1
        self.slider.value = 0
        self.show_frame(0)

    def _status_text(self, frame: int) -> str:
        scene = self.scene
        lines = [f"frame {frame}, t = {scene.motions[0].times[frame]:.3f} s", ""]
        for motion in scene.motions:
            lines.append(f"- **{motion.label}**: {motion.peak_text(frame)} at this frame; peak {motion.peak_text()} at frame {motion.peak_frame}")
        first = scene.motions[0]
        darkest = effort_text(first.load_scale, first.units[first.peak_actuator])
        colours = f"actuators pale (no force) to dark red ({darkest}, the largest peak shown: one scale for every design)"
        if scene.force_scale > 0:
            lines += ["", f"contact arrows: 10 cm = {0.1 / scene.force_scale:.4g} N; {colours}"]
        else:
            lines += ["", colours]
        return "\n".join(lines)

    def show_frame(self, frame: int) -> None:
        with self._lock, self.server.atomic():
            for nodes in self.nodes[self.task]:
                nodes.show(frame, self.show_forces.value)
            self.status.content = self._status_text(frame)

    def set_playing(self, playing: bool) -> None:
        self._playing = playing
        self.play_button.label = "Pause" if playing else "Play"

    def _play_loop(self) -> None:
        while not self._stop.is_set():
            times = self.scene.motions[0].times
            dt = float(times[1] - times[0]) if len(times) > 1 else 0.1
            if self._stop.wait(dt / float(self.speed.value)):
                return
            if self._playing:
                self.slider.value = (int(self.slider.value) + 1) % len(times)

    def stop(self) -> None:
        self._stop.set()
        self._player.join(timeout=2.0)
        self.server.stop()


def serve(scenes: dict[str, Scene], port: int, open_browser: bool = True, say: Callable[[str], object] = print) -> None:
    """Serve the scenes on 127.0.0.1 until Ctrl-C, opening a browser on them unless told not to."""
    serve_until_interrupted(Viewer(scenes, port), "viewer", open_browser, say)


def serve_until_interrupted(viewer: Viewer, label: str, open_browser: bool = True, say: Callable[[str], object] = print) -> None:
    """Say where a started viewer (or editor) is, open a browser on it unless told not to, and keep
    it serving until Ctrl-C; then stop it."""
    say(f"{label}: {viewer.url} (Ctrl-C to stop)")
    if open_browser:
        webbrowser.open(viewer.url)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        viewer.stop()
