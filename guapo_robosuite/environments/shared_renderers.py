"""One MuJoCo render context per model's render assets and image size, shared by the camera renderers of a process.

Making a ``mujoco.Renderer`` is ``mjr_makeContext``: it uploads every texture (with mipmaps), mesh, height field and
skin of the model into a new GL context. For PegInHole's scene (17 MB of textures, 348k mesh vertices) that takes
about 0.5–1 s on llvmpipe, far more than a frame, and it is paid again by every env a process makes (an evaluation
builds an env per setting; a hard reset builds a new model).

The context holds nothing that depends on the simulation state: ``mjr_render`` draws the ``mjvScene`` it is given,
which :meth:`SharedRenderers.update_scene` fills from *the caller's* model and data. So two models whose render assets
are equal can be drawn through one context. :func:`render_assets_key` is a digest of everything ``mjr_makeContext``
and ``Renderer.render`` read from the model (MuJoCo's ``render_context.c``): the ``vis`` and ``stat`` structs, every
texture, material, mesh, height field and skin array, and the planes' sizes and materials (geom type, size, material
and data id of every geom). Two PegInHole models of one task and arm have the same key whatever the box's pose;
another arm, task or texture gives another key, and so another context.

A renderer is leased by :meth:`SharedRenderers.acquire` and handed back by :meth:`SharedRenderers.release`; the
process keeps up to :data:`IDLE_RENDERERS` unleased ones for the next env, and closes the oldest beyond that. The pool
is per process: a forked child forgets the parent's (:mod:`~guapo_robosuite.environments.gl_backend` refuses EGL
there), and :func:`~guapo_robosuite.environments.gl_backend.close_all_renderers` closes every one at exit.
"""

from __future__ import annotations

import hashlib
import os
from collections import OrderedDict
from typing import Any

import mujoco
import numpy as np

from guapo_robosuite.environments.gl_backend import close_quietly, gl_context_class, on_close_all, renderer_with_backend

#: Unleased renderers a process keeps for its next env (each holds a GL context with the model's textures and meshes).
IDLE_RENDERERS = 2
#: MjModel array prefixes ``mjr_makeContext`` reads (textures, materials' texture repeat, meshes, height fields, skins).
ASSET_PREFIXES = ("tex_", "mat_", "mesh_", "hfield_", "skin_")
#: Per-geom arrays it reads for the plane geoms' grids (all geoms are hashed: cheap, and a plane may be any geom).
GEOM_FIELDS = ("geom_type", "geom_size", "geom_matid", "geom_dataid")
#: The ``mjVisual`` sub-structs (the off-screen buffer's size and samples, shadow size, quality, map, colours).
VISUAL_PARTS = ("global_", "quality", "headlight", "map", "scale", "rgba")
#: The counts of the uploaded assets.
COUNTS = ("ntex", "nmat", "nmesh", "nhfield", "nskin", "ngeom")


def _struct_bytes(struct: Any) -> bytes:
    """The public numeric fields of a MuJoCo struct (``mjVisual.global_``, ``mjStatistic``, ...), name and value."""
    parts = []
    for name in sorted(n for n in dir(struct) if not n.startswith("_")):
        value = getattr(struct, name)
        if callable(value):
            continue
        parts.append(name.encode() + np.ascontiguousarray(value, dtype=np.float64).tobytes())
    return b"|".join(parts)


def render_assets_key(model: mujoco.MjModel) -> bytes:
    """A digest of what a render context made from ``model`` holds (module docstring): equal keys, one context."""
    # SHA-256: an equality key over about 37 MB of arrays per PegInHole model; with the SHA extensions of current x86
    # and ARM CPUs it hashes about three times faster than BLAKE2b here (docs/benchmarks.md)
    digest = hashlib.sha256(usedforsecurity=False)
    for name in COUNTS:
        digest.update(name.encode() + int(getattr(model, name)).to_bytes(8, "little"))
    for part in VISUAL_PARTS:
        digest.update(part.encode() + _struct_bytes(getattr(model.vis, part)))
    digest.update(b"stat" + _struct_bytes(model.stat))
    names = sorted(n for n in dir(model) if n.startswith(ASSET_PREFIXES)) + list(GEOM_FIELDS)
    for name in names:
        value = getattr(model, name)
        if isinstance(value, np.ndarray):
            digest.update(name.encode() + str(value.dtype).encode() + str(value.shape).encode())
            digest.update(np.ascontiguousarray(value).view(np.uint8).data)
    return digest.digest()


class SharedRenderers:
    """The process's ``mujoco.Renderer`` s, one per (GL backend, :func:`render_assets_key`, width, height, lean), each
    leased to any number of camera renderers at once (a frame is one :meth:`update_scene` and one ``render``)."""

    def __init__(self, idle: int = IDLE_RENDERERS) -> None:
        self.idle_limit = int(idle)
        self._pid = os.getpid()
        self._leases: dict[tuple[Any, ...], int] = {}
        self._renderers: dict[tuple[Any, ...], mujoco.Renderer] = {}
        self._idle: OrderedDict[tuple[Any, ...], None] = OrderedDict()
        self._inherited: list[mujoco.Renderer] = []  # a forked child's copies of the parent's: never closed here
        self.made = 0  # renderers made by this process (each one a render context)

    def acquire(self, model: mujoco.MjModel, width: int, height: int, lean: bool) -> tuple[tuple[Any, ...], mujoco.Renderer]:
        """A renderer for ``model`` at ``width`` × ``height`` (its off-screen buffer settings as they are now), and the
        key to :meth:`release` it with. ``lean``: the caller turns shadows, reflections and the skybox off on its
        scene (renderers of both kinds are never shared)."""
        self._forget_if_forked()
        key = (gl_context_class(), render_assets_key(model), int(width), int(height), bool(lean))
        renderer = self._renderers.get(key)
        if renderer is None:
            renderer = self._renderers[key] = renderer_with_backend(model, height=int(height), width=int(width))
            self.made += 1
        self._idle.pop(key, None)
        self._leases[key] = self._leases.get(key, 0) + 1
        return key, renderer

    def release(self, key: tuple[Any, ...]) -> None:
        """Hand a lease back; a renderer no lease holds waits for the next env, up to :attr:`idle_limit` of them."""
        if key not in self._leases or os.getpid() != self._pid:
            return  # already handed back (close_all at exit clears them), or a forked child's copy of the parent's
        self._leases[key] -= 1
        if self._leases[key] > 0:
            return
        del self._leases[key]
        self._idle[key] = None
        while len(self._idle) > self.idle_limit:
            oldest, _ = self._idle.popitem(last=False)
            self._renderers.pop(oldest).close()

    def held(self) -> int:
        """Renderers this pool holds open now (leased or idle)."""
        return len(self._renderers)

    @staticmethod
    def update_scene(renderer: mujoco.Renderer, model: mujoco.MjModel, data: mujoco.MjData, camera_id: int,
                     option: mujoco.MjvOption) -> None:
        """Fill ``renderer``'s scene from ``model`` and ``data`` as seen by the fixed camera ``camera_id`` (what
        ``Renderer.update_scene`` does with the model it was made with)."""
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        camera.fixedcamid = int(camera_id)
        mujoco.mjv_updateScene(model, data, option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, renderer.scene)

    def close_all(self) -> None:
        """Close every renderer (the process is exiting, or a test wants a fresh pool); a forked child closes none of
        its parent's."""
        self._forget_if_forked()
        for renderer in self._renderers.values():
            close_quietly(renderer)
        self._renderers.clear()
        self._leases.clear()
        self._idle.clear()

    def _forget_if_forked(self) -> None:
        if os.getpid() != self._pid:  # the parent's contexts are not this process's to use or close
            self._pid = os.getpid()
            self._inherited.extend(self._renderers.values())  # kept referenced: their destructor would free them
            self._renderers, self._leases, self._idle = {}, {}, OrderedDict()


#: The process's pool (:class:`~guapo_robosuite.environments.rendering.CameraRenderer` leases from it).
SHARED = SharedRenderers()
on_close_all(SHARED.close_all)

__all__ = ["IDLE_RENDERERS", "SHARED", "SharedRenderers", "render_assets_key"]
