"""Make the simplified robot visual meshes in assets/robots/meshes/ (run once; the output is shipped).

    python tools/simplify_robot_meshes.py [--keep 0.1] [--min-faces 200]

robosuite's visual meshes of an arm and its gripper (the Panda's: 135k triangles) dominate a
software-rendered frame at the small sizes policies train on. Each mesh a visual geom (geom
group 1) uses is decimated with fast-simplification (quadric error metric) to `--keep` of its
faces, never below `--min-faces`, and written with its vertices in the file's own units into
one NPZ per robosuite robot: `<mesh name>.vert` (float32, n x 3) and `<mesh name>.face` (int32,
m x 3), plus `meta.json` (the source files' digests, the settings). The scene builder puts them
in place of the files (`RenderOptions.robot_meshes = "simplified"`). The meshes are robosuite's
work, under its MIT licence (assets/robots/meshes/LICENSE-robosuite).

Needs `pip install fast-simplification trimesh` (not dependencies of egoman-robot).
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import sys
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from egoman_robot.atomic_write import atomic_write
from egoman_robot.robots.model import arm_mjcf_path, gripper_mjcf_path, load_mjcf
from egoman_robot.sim.simplified_meshes import MESH_FOLDER, VISUAL_GROUP, simplified_mesh_path

ROBOTS = (("panda", "panda_gripper"), ("ur5e", "robotiq_gripper_85"))  # (robosuite robot, its gripper) of assets/robots


def visual_meshes(spec) -> dict[str, tuple[Path, np.ndarray]]:
    """Mesh name -> (file, scale) of every mesh a visual geom of the spec uses."""
    used = {g.meshname for g in spec.geoms if g.group == VISUAL_GROUP and g.meshname}
    return {m.name: (Path(m.file), np.asarray(m.scale, float)) for m in spec.meshes if m.name in used}


def simplify(path: Path, keep: float, min_faces: int) -> tuple[np.ndarray, np.ndarray, int]:
    import fast_simplification
    import trimesh

    mesh = trimesh.load(path, force="mesh", process=False)
    # One vertex per position: OBJ files repeat a vertex for each normal and texture coordinate,
    # and the decimation collapses shared edges only.
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    faces = len(mesh.faces)
    target = max(min_faces, int(round(keep * faces)))
    if target >= faces:
        return mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32), faces
    vert, face = fast_simplification.simplify(mesh.vertices.astype(np.float32), mesh.faces.astype(np.int32),
                                              target_reduction=1.0 - target / faces)
    return vert.astype(np.float32), face.astype(np.int32), faces


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--keep", type=float, default=0.1, help="fraction of each mesh's faces kept")
    p.add_argument("--min-faces", type=int, default=200, help="no mesh is cut below this many faces")
    args = p.parse_args(argv)
    MESH_FOLDER.mkdir(parents=True, exist_ok=True)
    for robot, gripper in ROBOTS:
        arrays: dict[str, np.ndarray] = {}
        sources, before, after = {}, 0, 0
        for spec in (load_mjcf(arm_mjcf_path(robot)), load_mjcf(gripper_mjcf_path(gripper))):
            for name, (path, _) in visual_meshes(spec).items():
                vert, face, faces = simplify(path, args.keep, args.min_faces)
                arrays[f"{name}.vert"], arrays[f"{name}.face"] = vert, face
                sources[name] = {"file": path.name, "blake2b": hashlib.blake2b(path.read_bytes(), digest_size=16).hexdigest(),
                                 "faces": faces, "kept": len(face)}
                before, after = before + faces, after + len(face)
        meta = {"robot": robot, "gripper": gripper, "keep": args.keep, "min_faces": args.min_faces, "meshes": sources}
        arrays["meta.json"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        out = simplified_mesh_path(robot)
        with atomic_write(out) as fh:
            fh.write(buffer.getvalue())
        print(f"{robot}: {len(sources)} meshes, {before} -> {after} faces ({after / before:.1%}); "
              f"{out} ({out.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
