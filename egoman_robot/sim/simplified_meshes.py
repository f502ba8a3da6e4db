"""The robot's visual meshes decimated for small cameras (tools/simplify_robot_meshes.py made them).

The Panda's visual meshes have 135k triangles; a software-rendered 128x128 frame spends most of
its time on them. The simplified ones keep a tenth of the faces (at least 200 a mesh), the same
names and materials, and take the files' place in the scene (RenderOptions.robot_meshes
"simplified"). Physics never sees them: the collision geoms are separate meshes.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import mujoco
import numpy as np

from egoman_robot.errors import EgomanError

MESH_FOLDER = Path(__file__).resolve().parents[2] / "assets" / "robots" / "meshes"
VISUAL_GROUP = 1  # robosuite puts an arm's and gripper's visual meshes in geom group 1


def simplified_mesh_path(robot: str) -> Path:
    """The NPZ of a robosuite robot's simplified visual meshes (its gripper's included)."""
    return MESH_FOLDER / f"{robot}_visual.npz"


@cache
def simplified_meshes(robot: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Mesh name -> (vertices (n, 3) float32 in the source file's units, faces (m, 3) int32)."""
    path = simplified_mesh_path(robot)
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError) as exc:
        raise EgomanError(f"no simplified visual meshes for robot {robot!r} ({path}: {exc}); "
                          "tools/simplify_robot_meshes.py makes them") from None
    meta = json.loads(arrays.pop("meta.json").tobytes())
    return {name: (arrays[f"{name}.vert"], arrays[f"{name}.face"]) for name in meta["meshes"]}


def use_simplified_meshes(spec: mujoco.MjSpec, robot: str) -> int:
    """Put the simplified meshes in place of the spec's files of the same names; returns how many."""
    meshes, replaced = simplified_meshes(robot), 0
    for mesh in spec.meshes:
        if mesh.name in meshes:
            vert, face = meshes[mesh.name]
            mesh.file = ""
            mesh.uservert = vert.ravel()
            mesh.userface = face.ravel()
            replaced += 1
    return replaced
