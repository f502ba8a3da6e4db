"""Offscreen rendering of a scene's cameras, cheap by default (no shadows, no reflections).

One GL context per renderer serves every image size up to the model's offscreen buffer (the
image is a viewport of it) and survives model rebuilds; only the MuJoCo render context is
remade when a task recompiles its model at reset.

MuJoCo chooses its GL backend when first imported (MUJOCO_GL). Without the variable, on a
Linux machine without a display, its default (GLFW) cannot open a context; we pick EGL there
ourselves, so rendering works headless without setting anything.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import sys
import weakref
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.sim.interface import DEFAULT_ROBOT_MESHES, ROBOT_MESHES, RobotMeshes
from egoman_robot.sim.scene import COLLISION_GROUP
from egoman_robot.sim.simplified_meshes import VISUAL_GROUP


@dataclass(frozen=True)
class RenderOptions:
    shadows: bool = False  # ~10x the cost of a frame with software rendering
    reflections: bool = False
    # Cameras whose images leave the robot out (its visual meshes, geom group 1), e.g. ("ego",)
    # for what the person would see: the arm at home hides much of the table from behind.
    hide_robot_in: tuple[str, ...] = ()
    # "visual": robosuite's detailed meshes (135k triangles, ~13 ms a 128x128 frame in software);
    # "simplified": the same decimated to 17k (sim/simplified_meshes.py);
    # "collision": the robot's collision meshes (15k triangles, plain grey, ~2.5 ms).
    robot_meshes: RobotMeshes = DEFAULT_ROBOT_MESHES

    def __post_init__(self) -> None:
        if self.robot_meshes not in ROBOT_MESHES:
            raise EgomanError(f"robot_meshes must be one of {', '.join(ROBOT_MESHES)}, not {self.robot_meshes!r}")


# What the person sees: the ego camera without the robot (the arm at home hides the table from
# behind); the training images, and the predictor's inputs, are made with it.
PERSON_VIEW = RenderOptions(hide_robot_in=("ego",))


def _gl_context_class() -> type:
    headless = sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if headless and not os.environ.get("MUJOCO_GL"):
        from mujoco.egl import GLContext

        return GLContext
    return mujoco.GLContext


class SceneRenderer:
    """RGB and segmentation images of a model's fixed cameras."""

    def __init__(self, options: RenderOptions = RenderOptions()) -> None:
        self.options = options
        self._gl: Any = None  # mujoco's GLContext of the platform's backend (EGL, OSMesa, GLFW)
        self._model: mujoco.MjModel | None = None
        self._context: mujoco.MjrContext | None = None
        self._scene: mujoco.MjvScene | None = None
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0  # sites are markers for code (robosuite's include a 20 m line)
        if options.robot_meshes == "collision":
            self._option.geomgroup[VISUAL_GROUP], self._option.geomgroup[COLLISION_GROUP] = 0, 1
        self._option_no_robot = mujoco.MjvOption()
        self._option_no_robot.sitegroup[:] = 0
        self._option_no_robot.geomgroup[VISUAL_GROUP] = 0
        self._assets: str | None = None  # _render_assets of the model the render context was made for
        self._gl_resources: list = []  # [GL context, MuJoCo render context], freed in that order's reverse
        weakref.finalize(self, _free, self._gl_resources).atexit = False  # at exit: _close_all
        _LIVE.add(self)

    def rgb(self, model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int) -> np.ndarray:
        """(height, width, 3) uint8 image of a named camera."""
        return self._render(model, data, camera, width, height, segment=False)

    def depth(self, model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int) -> np.ndarray:
        """(height, width) float64 planar depth (m, along the camera's axis) of a named camera,
        0 where nothing is within the far clipping plane. The robot is left out (as a real
        robot's self-filter leaves its own body out of its depth camera's points). Translucent
        geoms (0 < alpha < 1) count as solid: OpenGL writes no depth for them, a sensor sees them."""
        translucent = (model.geom_rgba[:, 3] > 0) & (model.geom_rgba[:, 3] < 1)
        alpha = model.geom_rgba[translucent, 3].copy()
        model.geom_rgba[translucent, 3] = 1.0
        try:
            self._render(model, data, camera, width, height, segment=False, hide_robot=True)
        finally:
            model.geom_rgba[translucent, 3] = alpha
        buffer = np.empty((height, width), dtype=np.float32)
        mujoco.mjr_readPixels(None, buffer, mujoco.MjrRect(0, 0, width, height), self._bound()[0])
        extent = model.stat.extent
        near, far = model.vis.map.znear * extent, model.vis.map.zfar * extent
        z = buffer[::-1].astype(np.float64)  # OpenGL's rows run bottom-up
        linear = near / (1.0 - z * (1.0 - near / far))  # the depth buffer is non-linear in z
        linear[z >= 1.0 - 1e-7] = 0.0  # the far plane: no return
        return linear

    def geom_ids(self, model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int) -> np.ndarray:
        """(height, width) int32: the geom id seen at each pixel, -1 where none."""
        image = self._render(model, data, camera, width, height, segment=True).astype(np.int64)
        segid = image[..., 0] + (image[..., 1] << 8) + (image[..., 2] << 16)  # 0 = nothing, else index + 1
        scene = self._bound()[1]
        geoms = scene.geoms[: scene.ngeom]
        lookup = np.full(len(geoms) + 1, -1, dtype=np.int32)
        for index, geom in enumerate(geoms):
            if geom.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[index + 1] = geom.objid
        return lookup[np.clip(segid, 0, len(geoms))]

    def close(self) -> None:
        _free(self._gl_resources)
        self._gl = self._context = self._scene = self._model = self._assets = None

    def _render(self, model, data, camera: str, width: int, height: int, segment: bool,
                hide_robot: bool = False) -> np.ndarray:
        max_w, max_h = model.vis.global_.offwidth, model.vis.global_.offheight
        if not (0 < width <= max_w and 0 < height <= max_h):
            raise EgomanError(f"image size {width}x{height} outside 1x1 .. {max_w}x{max_h} (the offscreen buffer)")
        if model is not self._model:
            self._bind(model)
        context, scene = self._bound()
        self._gl.make_current()
        self._camera.fixedcamid = model.camera(camera).id
        option = self._option_no_robot if hide_robot or camera in self.options.hide_robot_in else self._option
        mujoco.mjv_updateScene(model, data, option, None, self._camera, mujoco.mjtCatBit.mjCAT_ALL, scene)
        scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment
        rect = mujoco.MjrRect(0, 0, width, height)
        mujoco.mjr_render(rect, scene, context)
        image = np.empty((height, width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(image, None, rect, context)
        return image[::-1].copy()  # OpenGL's rows run bottom-up; contiguous for video and torch

    def _bound(self) -> tuple[mujoco.MjrContext, mujoco.MjvScene]:
        """The render context and scene of the bound model."""
        if self._context is None or self._scene is None:
            raise EgomanError("the renderer has no model bound (closed, or nothing rendered yet)")
        return self._context, self._scene

    def _bind(self, model: mujoco.MjModel) -> None:
        if self._gl is None:
            self._gl = _gl_context_class()(model.vis.global_.offwidth, model.vis.global_.offheight)
            self._gl_resources[:] = [self._gl]
            _register_exit_cleanup()
        self._gl.make_current()
        # A task recompiles its model at every reset, but the render context holds only what
        # a reset leaves alone (meshes, textures, buffers): keep it when those are the same.
        assets = _render_assets(model)
        if self._context is None or assets != self._assets:
            if self._context is not None:
                self._context.free()
            self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100)
            self._gl_resources[1:] = [self._context]
            self._assets = assets
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=2000)
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.options.shadows
        self._scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.options.reflections
        self._model = model


def _render_assets(model: mujoco.MjModel) -> str:
    """A digest of everything mjr_makeContext uploads from a model (meshes, textures, height
    fields, skins, flexes, the offscreen buffer and quality settings)."""
    digest = hashlib.blake2b(digest_size=16)
    g, q = model.vis.global_, model.vis.quality
    digest.update(np.array([g.offwidth, g.offheight, q.shadowsize, q.offsamples, q.numslices, q.numstacks,
                            q.numquads, model.nmesh, model.ntex, model.nhfield, model.nskin, model.nflex]).tobytes())
    for name in ("mesh_vert", "mesh_normal", "mesh_texcoord", "mesh_face", "mesh_vertadr", "tex_data", "tex_width",
                 "tex_height", "tex_type", "hfield_data", "hfield_size", "skin_vert", "skin_face", "flex_vert"):
        array = getattr(model, name, None)
        if array is not None:
            digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


_LIVE: weakref.WeakSet = weakref.WeakSet()  # renderers not yet garbage-collected
_exit_registered = False


def _register_exit_cleanup() -> None:
    """Close the live renderers at exit before MuJoCo's EGL module terminates its display: it
    registers that when its first context is made, and exit handlers run last-first."""
    global _exit_registered
    if not _exit_registered:
        atexit.register(_close_all)
        _exit_registered = True


def _close_all() -> None:
    for renderer in list(_LIVE):
        try:
            renderer.close()
        except Exception:  # EGL may be torn down before this runs; the process's end frees the rest
            _LIVE.discard(renderer)


def _free(resources: list) -> None:
    """Free the MuJoCo render context while its GL context is current, then the GL context."""
    if resources:
        resources[0].make_current()
        for resource in reversed(resources):
            resource.free()
        resources.clear()
