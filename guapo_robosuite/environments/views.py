"""PegInHole's camera frames: the wrist camera π_RL sees, the workspace camera perception sees, and any named camera.

:class:`CameraViews` is the part of :class:`~guapo_robosuite.environments.peg_in_hole.PegInHole` that renders: one
renderer per (camera, size), made when the camera first renders (:class:`~.rendering.RendererCache`), lean for the
wrist camera (``lean_wrist_render``) and full-scene for the others. The workspace view carries the camera's
intrinsics K (from MuJoCo's vertical field of view: f = (h/2) / tan(fovy/2)) and its pose in OpenCV's convention,
and :meth:`CameraViews.box_cuboid` the box model that PnP fits (§III-A, §IV-A).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from guapo_robosuite.compat import mj_data, mj_model
from guapo_robosuite.controllers.step_clock import StepClock
from guapo_robosuite.environments.cameras import WRIST_CAMERA
from guapo_robosuite.environments.config import PegInHoleConfig
from guapo_robosuite.environments.gl_backend import gl_context_class
from guapo_robosuite.environments.rendering import CameraRenderer, RendererCache
from guapo_robosuite.environments.scene import GLOBAL_CAMERA, task_view_geoms
from guapo_robosuite.errors import EnvStateError

if TYPE_CHECKING:
    from guapo_robosuite.perception.camera import GlobalCameraView
    from guapo_robosuite.perception.cuboid import Cuboid

FloatArray = NDArray[np.float64]


class CameraViews:
    """The rendering half of PegInHole (a mixin: it reads the env's ``sim`` and ``config``).

    The env calls :meth:`init_views` in its constructor, before robosuite's, with whether it has an off-screen
    renderer.
    """

    sim: Any
    config: PegInHoleConfig
    step_clock: StepClock  # every frame's time goes to its ``render``
    box_body_id: int  # the task view draws these bodies' geoms (and their children's)
    peg_body_id: int

    def init_views(self, has_offscreen: bool) -> None:
        """No renderer yet; ``has_offscreen``: robosuite's ``has_offscreen_renderer`` (without it nothing renders)."""
        if has_offscreen:
            gl_context_class()  # a GL backend that cannot render here is an error now, not at the first frame
        self._has_offscreen = has_offscreen
        self._renderers = RendererCache()
        self._wrist_renderer: CameraRenderer | None = None
        self._global_renderer: CameraRenderer | None = None
        self._task_geoms: tuple[Any, tuple[int, ...]] | None = None  # (MuJoCo model, the task view's geoms)

    @property
    def has_offscreen(self) -> bool:
        """Whether the env renders camera frames (robosuite's ``has_offscreen_renderer``)."""
        return self._has_offscreen

    def _renderer(self, camera_name: str, width: int, height: int) -> CameraRenderer:
        """The renderer of one camera at one size: lean for the wrist camera (``lean_wrist_render``), else full."""
        if not self._has_offscreen:
            raise EnvStateError("this PegInHole was made with has_offscreen_renderer=False, so it renders no camera "
                                "frame: make it with has_offscreen_renderer=True (robosuite's default)")
        lean = camera_name == WRIST_CAMERA and self.config.lean_wrist_render
        model = mj_model(self.sim)
        only = None
        if lean and self.config.wrist_view_geoms == "task":  # computed once per MuJoCo model
            if self._task_geoms is None or self._task_geoms[0] is not model:
                self._task_geoms = (model, task_view_geoms(model, {self.box_body_id, self.peg_body_id}))
            only = self._task_geoms[1]
        return self._renderers.get(model, camera_name, width, height, lean, only)

    def close_renderers(self) -> None:
        """Free every renderer (their GL contexts); a later frame makes a new one."""
        self._renderers.close()
        self._wrist_renderer = self._global_renderer = None

    def close(self) -> None:
        """robosuite's ``close`` (viewer and simulation), after :meth:`close_renderers`."""
        self.close_renderers()
        super().close()  # type: ignore[misc]  # the env class this mixin comes before (ManipulationEnv)

    def render_camera_frame(
        self, camera_name: str, width: int, height: int, depth: bool = False
    ) -> tuple[NDArray[np.uint8], NDArray[np.float32] | None]:
        """One camera's frame, uint8 (height, width, 3), top row first, and, with ``depth``, its depth map in
        robosuite's convention (float32 (height, width, 1), normalised buffer in [0, 1]), else None. The wrist camera
        is rendered lean (``lean_wrist_render``), the others with the full scene."""
        renderer = self._renderer(camera_name, width, height)
        data = mj_data(self.sim)
        start = time.perf_counter()
        frame = renderer.render(data), (renderer.render_depth(data) if depth else None)
        self.step_clock.render += time.perf_counter() - start
        return frame

    def render_wrist(self) -> NDArray[np.uint8]:
        """The wrist camera frame, uint8 (size, size, 3), OpenCV orientation."""
        size = self.config.wrist_camera_size_px
        self._wrist_renderer = self._renderer(WRIST_CAMERA, size, size)
        return self._timed_frame(self._wrist_renderer)

    def render_global(self) -> NDArray[np.uint8]:
        """The workspace camera frame, uint8 (height, width, 3), rendered on request (perception at reset)."""
        c = self.config
        self._global_renderer = self._renderer(GLOBAL_CAMERA, c.global_camera_width_px, c.global_camera_height_px)
        return self._timed_frame(self._global_renderer)

    def _timed_frame(self, renderer: CameraRenderer) -> NDArray[np.uint8]:
        """``renderer``'s frame of the current state, its time added to ``step_clock.render``."""
        start = time.perf_counter()
        frame = renderer.render(mj_data(self.sim))
        self.step_clock.render += time.perf_counter() - start
        return frame

    def global_camera_pose(self) -> tuple[FloatArray, FloatArray, float]:
        """(cam_xpos (3,), cam_xmat (3, 3), fovy_deg) of the workspace camera, MuJoCo convention."""
        cid = self.sim.model.camera_name2id(GLOBAL_CAMERA)
        return (
            np.array(self.sim.data.cam_xpos[cid]),
            np.array(self.sim.data.cam_xmat[cid]).reshape(3, 3),
            float(self.sim.model.cam_fovy[cid]),
        )

    def global_view(self, render: bool = True) -> GlobalCameraView:
        """The workspace camera frame with its intrinsics (from MuJoCo's fovy) and pose (OpenCV convention); with
        ``render=False`` a black frame of the same size, nothing drawn (for a detector that reads no pixel)."""
        from guapo_robosuite.perception.camera import CameraIntrinsics, GlobalCameraView, mujoco_cam_to_opencv

        pos, xmat, fovy = self.global_camera_pose()
        c = self.config
        width, height = c.global_camera_width_px, c.global_camera_height_px
        intrinsics = CameraIntrinsics.from_fovy(fovy, width, height)
        image = self.render_global() if render else np.zeros((height, width, 3), np.uint8)
        return GlobalCameraView(image, intrinsics, mujoco_cam_to_opencv(pos, xmat))

    def box_cuboid(self) -> Cuboid:
        """The box's cuboid model for pose estimation: its real size, and the hole opening in the box frame."""
        from guapo_robosuite.perception.cuboid import Cuboid

        c = self.config
        return Cuboid(
            size_m=np.array([c.box_size_xy_m, c.box_size_xy_m, c.box_height_m]),
            hole_offset_box_m=np.array([0.0, 0.0, c.box_height_m / 2]),
        )
