"""A URDF link's visual meshes: `<visual><origin/><geometry><mesh filename scale/></geometry></visual>`.

Only meshes are carried (comorph draws its own box for every link, so a URDF's box, cylinder or
sphere adds nothing). A mesh file is found from its `filename`:
- `package://NAME/rest`: the folder of package NAME, searched up the tree from the URDF's own
  folder (a folder called NAME, or one whose `package.xml` names NAME, or a NAME folder beside
  one of the URDF's ancestors, as in a ROS workspace), then `rest` inside it;
- `file:///absolute/path`, an absolute path, or a path relative to the URDF's folder.
A mesh that cannot be found, or whose format no loader reads, is left out with a note: the link
is then drawn as its box only.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from comorph.model.spatial import rpy_rotation

MESH_FORMATS = (".stl", ".obj", ".dae")  # what trimesh reads (and MuJoCo's STL/OBJ loaders, after conversion for DAE)
_PACKAGE_NAME = re.compile(r"<name>\s*([^<\s]+)\s*</name>")


@dataclass
class UrdfVisual:
    mesh: Path  # the mesh file, resolved
    scale: np.ndarray  # (3,) of <mesh scale>
    rotation: np.ndarray  # R of the visual's <origin rpy> in the link frame
    position: np.ndarray  # its <origin xyz>


def read_visuals(element: ET.Element, link: str, urdf_path: Path, notes: list[str]) -> list[UrdfVisual]:
    """The mesh visuals of a <link> element; a missing or unreadable mesh adds a note instead."""
    visuals = []
    for visual in element.findall("visual"):
        mesh = visual.find("geometry/mesh")
        if mesh is None or not mesh.get("filename"):
            continue
        filename = mesh.get("filename")
        path = resolve_mesh(filename, urdf_path)
        if path is None:
            notes.append(f"link '{link}': mesh '{filename}' not found; drawn as a box")
            continue
        if path.suffix.lower() not in MESH_FORMATS:
            notes.append(f"link '{link}': mesh '{filename}' is a {path.suffix or 'suffix-less'} file, not one of {list(MESH_FORMATS)}; drawn as a box")
            continue
        scale = _three(mesh.get("scale"), [1.0, 1.0, 1.0])
        origin = visual.find("origin")
        xyz = _three(None if origin is None else origin.get("xyz"), [0.0, 0.0, 0.0])
        rpy = _three(None if origin is None else origin.get("rpy"), [0.0, 0.0, 0.0])
        if scale is None or xyz is None or rpy is None:
            notes.append(f"link '{link}': the <visual> of mesh '{filename}' has a scale or origin that is not three numbers; drawn as a box")
            continue
        visuals.append(UrdfVisual(path, scale, rpy_rotation(np.rad2deg(rpy)), xyz))
    return visuals


def _three(text: str | None, default: list[float]) -> np.ndarray | None:
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError:
        return None
    return values if values.shape == (3,) and np.all(np.isfinite(values)) else None


def resolve_mesh(filename: str, urdf_path: Path) -> Path | None:
    """The existing file a URDF mesh `filename` names, or None (see the module docstring)."""
    if filename.startswith("package://"):
        name, _, rest = filename[len("package://"):].lstrip("/").partition("/")
        for folder in package_folders(name, urdf_path):
            if (folder / rest).is_file():
                return (folder / rest).resolve()
        return None
    path = Path(filename[len("file://"):]) if filename.startswith("file://") else Path(filename)
    if not path.is_absolute():
        path = urdf_path.parent / path
    return path.resolve() if path.is_file() else None


def package_folders(name: str, urdf_path: Path) -> list[Path]:
    """Candidate folders of package `name`, nearest the URDF first."""
    folders = []
    for ancestor in Path(urdf_path).resolve().parents:
        if ancestor.name == name or _package_xml_name(ancestor) == name:
            folders.append(ancestor)
        if (ancestor / name).is_dir():
            folders.append(ancestor / name)
    return folders


def _package_xml_name(folder: Path) -> str | None:
    manifest = folder / "package.xml"
    if not manifest.is_file():
        return None
    try:
        match = _PACKAGE_NAME.search(manifest.read_text(errors="replace"))
    except OSError:
        return None
    return match.group(1) if match else None
