"""The visual meshes of a design (a spec's `visual` entries, from a URDF's `<visual>` meshes), placed
in their link frames at that design, for the viewer and the URDF and MJCF exports.

A mesh is drawn only; the dynamics come from the link's mass and inertia. Its file is the spec's
`mesh` path (absolute, or relative to the spec's folder); a file that is missing or that trimesh
cannot read is left out, and the link is drawn as its box.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from comorph.model.robot import Robot
from comorph.model.spatial import rpy_rotation


@dataclass(frozen=True)
class PlacedMesh:
    link: str  # a link name, or the base's
    file: Path  # the mesh file (STL, OBJ or DAE)
    scale: np.ndarray  # (3,)
    position: np.ndarray  # (3,) of the mesh origin in the link frame, at the design
    rotation: np.ndarray  # (3, 3) of the mesh axes in the link frame


def mesh_file(robot: Robot, mesh: str) -> Path:
    path = Path(mesh)
    if not path.is_absolute() and robot.spec.directory is not None:
        path = robot.spec.directory / path
    return path


def placed_meshes(robot: Robot, design: np.ndarray) -> list[PlacedMesh]:
    """Every visual mesh of the spec whose file exists, placed at `design` (an 'end' anchor follows
    the link's length)."""
    spec = robot.spec
    owners = [(spec.base.name, spec.base.visual)] + [(link.name, link.visual) for link in spec.links]
    placed = []
    for link, visuals in owners:
        for visual in visuals or []:
            file = mesh_file(robot, visual.mesh)
            if not file.is_file():
                continue
            local = robot.local_point(link, visual.anchor, visual.offset)
            position = ca.Function("mesh_position", [robot.p], [local])(np.asarray(design, dtype=float)).full().ravel()
            placed.append(PlacedMesh(link, file, np.asarray(visual.scale, dtype=float), position, rpy_rotation(visual.rpy_deg)))
    return placed


@lru_cache(maxsize=256)
def mesh_triangles(file: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices (n, 3), faces (m, 3)) of a mesh file, unscaled, every part of a scene merged; None
    when trimesh cannot read it."""
    import trimesh  # only when a mesh is drawn or converted

    try:
        loaded = trimesh.load(file, force="mesh", process=False)
    except Exception:  # any reader failure means the same: draw the box instead
        return None
    if not isinstance(loaded, trimesh.Trimesh) or not len(loaded.faces):
        return None
    return np.asarray(loaded.vertices, dtype=float), np.asarray(loaded.faces, dtype=np.int32)
