"""The decimated robot visual meshes: made from today's robosuite files, a tenth of their faces,
drawn like the originals at a policy camera's size, invisible to the physics."""

import hashlib
import json

import mujoco
import numpy as np
import pytest

from egoman_robot.robots.model import arm_mjcf_path, gripper_mjcf_path, load_mjcf
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.registry import make_task
from egoman_robot.sim.render import RenderOptions
from egoman_robot.sim.simplified_meshes import VISUAL_GROUP, simplified_mesh_path, simplified_meshes, use_simplified_meshes


def _visual_mesh_files(spec) -> dict[str, str]:
    used = {g.meshname for g in spec.geoms if g.group == VISUAL_GROUP and g.meshname}
    return {m.name: m.file for m in spec.meshes if m.name in used}


@pytest.mark.parametrize("robot_name", ["panda", "ur5e"])
def test_every_visual_mesh_is_replaced_by_a_tenth_of_it_made_from_todays_files(robot_name):
    arm = load_robot(robot_name).arms[0]
    with np.load(simplified_mesh_path(arm.robosuite_robot), allow_pickle=False) as npz:
        meta = json.loads(npz["meta.json"].tobytes())
    specs = [load_mjcf(arm_mjcf_path(arm)), load_mjcf(gripper_mjcf_path(arm))]
    files = {name: path for spec in specs for name, path in _visual_mesh_files(spec).items()}
    assert set(files) == set(meta["meshes"])
    for name, path in files.items():  # a robosuite upgrade that changes a mesh shows up here
        digest = hashlib.blake2b(open(path, "rb").read(), digest_size=16).hexdigest()
        assert digest == meta["meshes"][name]["blake2b"], name
    assert sum(use_simplified_meshes(spec, arm.robosuite_robot) for spec in specs) == len(files)
    kept = sum(len(face) for _, face in simplified_meshes(arm.robosuite_robot).values())
    before = sum(m["faces"] for m in meta["meshes"].values())
    assert kept < 0.2 * before, (kept, before)


def test_the_simplified_robot_looks_like_the_detailed_one_and_moves_the_same():
    tasks = {m: make_task("open-cabinet", seed=3, render_options=RenderOptions(robot_meshes=m))
             for m in ("visual", "simplified", "collision")}
    images = {m: t.render("front", 128, 128).astype(np.int16) for m, t in tasks.items()}
    near = np.abs(images["simplified"] - images["visual"]).mean()
    far = np.abs(images["collision"] - images["visual"]).mean()  # grey hulls: what "looks different" measures
    assert near < 2.0 and near < far / 3, (near, far)
    faces = {m: int(t.model.mesh_facenum.sum()) for m, t in tasks.items()}
    assert faces["simplified"] < 0.3 * faces["visual"]
    for task in tasks.values():  # the same servo targets: the arm ends in the same place
        task.data.ctrl[:] = task.data.qpos[: task.model.nu] + 0.05
        for _ in range(200):
            mujoco.mj_step(task.model, task.data)
    np.testing.assert_array_equal(tasks["simplified"].data.qpos, tasks["visual"].data.qpos)
