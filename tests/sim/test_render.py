"""The renderer keeps its render context across a task's resets only when that is invisible."""

import mujoco
import numpy as np

from egoman_robot.sim.registry import make_task
from egoman_robot.sim.render import _render_assets


def test_a_kept_render_context_renders_what_a_fresh_one_does():
    task = make_task("open-drawer", seed=1)
    try:
        task.render("front", 96, 96)
        context = task._renderer._context
        task.reset(2)  # a new model (other sizes and poses), the same meshes and textures
        kept = [task.render(camera, 96, 96) for camera in task.camera_names]
        assert task._renderer._context is context
    finally:
        task.close()
    fresh = make_task("open-drawer", seed=2)
    try:
        for camera, image in zip(fresh.camera_names, kept):
            np.testing.assert_array_equal(fresh.render(camera, 96, 96), image)
    finally:
        fresh.close()


def test_other_meshes_textures_or_buffers_need_a_new_context():
    plain = "<mujoco><worldbody><geom type='box' size='.1 .1 .1'/></worldbody></mujoco>"
    textured = ("<mujoco><asset><texture name='t' type='2d' builtin='checker' width='32' height='32'/>"
                "<material name='m' texture='t'/></asset>"
                "<worldbody><geom type='box' size='.1 .1 .1' material='m'/></worldbody></mujoco>")
    moved = plain.replace("size='.1 .1 .1'", "size='.2 .1 .1' pos='0 0 1'")  # what a reset changes
    digest = [_render_assets(mujoco.MjModel.from_xml_string(xml)) for xml in (plain, moved, textured)]
    assert digest[0] == digest[1] != digest[2]
    model = mujoco.MjModel.from_xml_string(plain)
    model.vis.global_.offwidth += 16  # the offscreen buffer lives in the context
    assert _render_assets(model) != digest[0]
