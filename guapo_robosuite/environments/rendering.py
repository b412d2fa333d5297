"""Off-screen camera rendering for the PegInHole env, created inside the process that uses it.

robosuite renders every camera through one context with shadows, reflections, the skybox and the
Panda's 352k-vertex visual meshes; a 64×64 wrist frame then costs about 85 ms on llvmpipe. The wrist
camera only needs the peg, the box and the table, so the lean wrist view turns those features off
and hides the robot's link meshes (moved to :data:`ROBOT_VISUAL_GROUP`), which brings a frame to a
few milliseconds. The global workspace camera, rendered once per reset, keeps the full scene, as do the
other cameras a user names (``camera_names``). The render contexts (GL context, uploaded textures and meshes) are the
process's, shared by every env whose model has the same render assets (:mod:`~.shared_renderers`). Each GL context
is the backend ``MUJOCO_GL`` names when it is made (:mod:`~guapo_robosuite.environments.gl_backend`), whatever
MuJoCo chose at its import. Every frame is top row first (OpenCV's convention), whatever
``robosuite.macros.IMAGE_CONVENTION`` says.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.compat import set_offscreen_render_context
from guapo_robosuite.environments.gl_backend import register_exit_hook
from guapo_robosuite.environments.shared_renderers import SHARED

#: MuJoCo geom group that holds the robot's visual meshes (robosuite puts all visuals in group 1).
ROBOT_VISUAL_GROUP = 3
#: MuJoCo geom group no renderer draws: where the task view's hidden geoms wait out a frame.
HIDDEN_GROUP = 5


class CameraRenderer:
    """Renders one named camera of a model to uint8 RGB (H, W, 3), top row first (OpenCV orientation).

    Args:
        model: the MuJoCo model.
        camera_name: the camera to render.
        width, height: image size, pixels.
        lean: if True, no shadows, reflections, skybox or multisample anti-aliasing, and robot link
            meshes are hidden. (4× MSAA alone doubles the llvmpipe cost of a 64×64 frame.)
        only_geoms: (lean only) if given, the only geoms drawn, and no site (the task view,
            ``PegInHoleConfig.wrist_view_geoms='task'``): the other geoms of the drawn groups wait out each frame in
            :data:`HIDDEN_GROUP` (geom groups do not enter the physics).
    """

    def __init__(self, model: mujoco.MjModel, camera_name: str, width: int, height: int, lean: bool,
                 only_geoms: tuple[int, ...] | None = None):
        self.model = model
        self.camera_id = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name))
        if self.camera_id < 0:
            raise KeyError(f"camera {camera_name!r} not in the model")
        samples = int(model.vis.quality.offsamples)
        # grow the off-screen framebuffer where the image is larger (robosuite's MjRenderContext does the same)
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), int(width))
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), int(height))
        if lean:
            model.vis.quality.offsamples = 0  # read when the GL context's buffers are made
        self._lease: tuple[Any, ...] | None = None
        self._pool = SHARED
        try:  # the process's context for these render assets and this size (shared_renderers)
            self._lease, self.renderer = self._pool.acquire(model, width, height, lean)
        finally:
            model.vis.quality.offsamples = samples
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 0
        self.option.geomgroup[1] = 1  # visual geoms of the table, box and peg
        self.option.geomgroup[2] = 1
        self.option.geomgroup[ROBOT_VISUAL_GROUP] = 0 if lean else 1
        self.lean = lean
        if lean:
            flags = self.renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        self.hidden_geoms: NDArray[np.int64] | None = None
        if lean and only_geoms is not None:
            drawn = np.asarray(self.option.geomgroup, dtype=bool)[np.clip(model.geom_group, 0, len(self.option.geomgroup) - 1)]
            drawn[np.asarray(only_geoms, dtype=np.int64)] = False
            self.hidden_geoms = np.flatnonzero(drawn)
            self.option.sitegroup[:] = 0

    def render(self, data: mujoco.MjData) -> NDArray[np.uint8]:
        """The current frame, uint8 (height, width, 3)."""
        hidden = self.hidden_geoms
        if hidden is None:
            self._update_scene(data)
        else:  # the scene is built without the hidden geoms; their groups are put back at once
            groups = self.model.geom_group[hidden].copy()
            self.model.geom_group[hidden] = HIDDEN_GROUP
            try:
                self._update_scene(data)
            finally:
                self.model.geom_group[hidden] = groups
        return self.renderer.render()

    def _update_scene(self, data: mujoco.MjData) -> None:
        """The shared renderer's scene from this model and ``data`` (the context may be another model's of equal
        render assets: :mod:`~guapo_robosuite.environments.shared_renderers`)."""
        self._pool.update_scene(self.renderer, self.model, data, self.camera_id, self.option)

    def render_depth(self, data: mujoco.MjData) -> NDArray[np.float32]:
        """The current depth map in robosuite's convention: float32 (height, width, 1), the normalised depth buffer
        in [0, 1] that ``robosuite.utils.camera_utils.get_real_depth_map`` turns into metres. (MuJoCo's renderer
        gives metres ``d``; this is ``(1 - near / d) / (1 - near / far)``, the inverse of robosuite's map.)"""
        self._update_scene(data)
        self.renderer.enable_depth_rendering()
        try:
            metres = self.renderer.render().astype(np.float64)
        finally:
            self.renderer.disable_depth_rendering()
        extent = float(self.model.stat.extent)
        near, far = float(self.model.vis.map.znear) * extent, float(self.model.vis.map.zfar) * extent
        buffer = (1.0 - near / np.maximum(metres, near)) / (1.0 - near / far)
        return np.clip(buffer, 0.0, 1.0).astype(np.float32)[..., None]

    def close(self) -> None:
        """Hand the shared renderer back (the process keeps a few for its next env)."""
        lease, self._lease = getattr(self, "_lease", None), None
        if lease is not None:
            self._pool.release(lease)

    def __del__(self) -> None:  # an env dropped without close: its lease goes back all the same
        self.close()


class RendererCache:
    """One :class:`CameraRenderer` per (camera, width, height, lean, only_geoms) of the current model, made on first
    use.

    A new MuJoCo model (hard reset, ``reset_from_xml_string``) closes the renderers of the old one."""

    def __init__(self) -> None:
        self._model: mujoco.MjModel | None = None
        self._renderers: dict[tuple[Any, ...], CameraRenderer] = {}

    def get(self, model: mujoco.MjModel, camera_name: str, width: int, height: int, lean: bool,
            only_geoms: tuple[int, ...] | None = None) -> CameraRenderer:
        if model is not self._model:
            self.close()
            self._model = model
        key = (camera_name, int(width), int(height), bool(lean), only_geoms)
        renderer = self._renderers.get(key)
        if renderer is None:
            renderer = self._renderers[key] = CameraRenderer(model, camera_name, int(width), int(height), lean, only_geoms)
        return renderer

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
        self._model = None


class DeferredRenderContext:
    """robosuite's off-screen render context (``sim._render_context_offscreen``), made when first used, and current
    whenever it renders.

    robosuite makes one at every reset of an env with ``has_offscreen_renderer``: an EGL context and an MjrContext
    that holds every mesh and texture of the model, about 0.6 s on llvmpipe. PegInHole renders its own camera frames
    (:class:`CameraRenderer`, each with its GL context), so it puts this in the context's place: robosuite's context
    is made only when something uses it, ``env.sim.render(...)`` for instance, and :meth:`render` and
    :meth:`read_pixels` make its GL context current first (robosuite's own do not, and would draw into whichever of
    PegInHole's contexts rendered last). The geom groups robosuite sets at each reset (``vopt``) are kept and handed
    to the context when it is made; every other attribute is the context's.
    """

    offscreen = True  # what MjSim.add_render_context asserts of a context

    def __init__(self, sim: Any, device_id: int) -> None:
        self._sim = sim
        self._device_id = device_id
        self._context: Any = None
        self.vopt = mujoco.MjvOption()

    @property
    def made(self) -> bool:
        """Whether robosuite's context has been made."""
        return self._context is not None

    def _current(self) -> Any:
        """robosuite's context, made on the first call, with its GL context current."""
        if self._context is None:
            from robosuite.utils.binding_utils import MjRenderContextOffscreen

            self._context = MjRenderContextOffscreen(self._sim, device_id=self._device_id)
            register_exit_hook()  # after robosuite's EGL exit hook, which its first context registers
            self._context.vopt = self.vopt
            set_offscreen_render_context(self._sim, self)  # the context registered itself in this object's place
        self._context.gl_ctx.make_current()
        return self._context

    def render(self, *args: Any, **kwargs: Any) -> Any:
        return self._current().render(*args, **kwargs)

    def read_pixels(self, *args: Any, **kwargs: Any) -> Any:
        return self._current().read_pixels(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:  # reached only for names this object does not hold
        if name.startswith("__") or "_sim" not in self.__dict__:
            raise AttributeError(name)
        return getattr(self._current(), name)


def look_at_quat_wxyz(eye_world: NDArray[np.float64], target_world: NDArray[np.float64]) -> NDArray[np.float64]:
    """Quaternion (w, x, y, z) of a MuJoCo camera at ``eye_world`` looking at ``target_world``, world z up.

    MuJoCo cameras look along their -z axis with +y up, so the columns of R_world_cam are
    (right, up, -forward).
    """
    forward = np.asarray(target_world, dtype=np.float64) - np.asarray(eye_world, dtype=np.float64)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.array([0.0, 0.0, 1.0]))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rot = np.column_stack((right, up, -forward))
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    return quat


def wrist_camera_quat_wxyz(pos_hand: NDArray[np.float64], tilt_deg: float) -> NDArray[np.float64]:
    """Quaternion (w, x, y, z) of a hand-mounted MuJoCo camera at ``pos_hand`` (hand frame, metres), relative to the hand.

    At ``tilt_deg`` = 0 the camera looks along hand +z (the peg axis, towards the tip) with its image up along the
    radial direction r = (x, y, 0) / |(x, y)| of its position; for ``pos_hand`` on hand +x this is robosuite's stock
    Panda eye_in_hand orientation (0, 0.7071, 0.7071, 0). A tilt turns the viewing direction towards the peg axis by
    ``tilt_deg`` degrees, in the plane spanned by hand +z and r: forward = cos(t) z - sin(t) r, up = sin(t) z + cos(t) r.
    A position on the peg axis (no radial direction) is treated as being on hand +x.
    """
    p = np.asarray(pos_hand, dtype=np.float64)
    radial = np.array([p[0], p[1], 0.0])
    norm = float(np.linalg.norm(radial))
    radial = radial / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
    t = np.radians(float(tilt_deg))
    z = np.array([0.0, 0.0, 1.0])
    forward = np.cos(t) * z - np.sin(t) * radial
    up = np.sin(t) * z + np.cos(t) * radial
    rot = np.column_stack((np.cross(forward, up), up, -forward))  # MuJoCo camera axes (right, up, back)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    return quat
