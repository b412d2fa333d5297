"""The OpenGL backend PegInHole's camera renderers use, whatever order robosuite, MuJoCo and this package were imported.

MuJoCo fixes the GL context class of ``mujoco.Renderer`` when it is first imported, from ``MUJOCO_GL`` at that moment
(unset: GLFW, which needs a display). robosuite imports MuJoCo and only afterwards sets ``MUJOCO_GL=egl``
(``robosuite.utils.binding_utils``, with robosuite's default ``MUJOCO_GPU_RENDERING``), and this package sets
``MUJOCO_GL=egl`` where it is unset; so after ``import robosuite`` (or ``import mujoco``) with ``MUJOCO_GL`` unset,
robosuite's own contexts are EGL but ``mujoco.Renderer``'s are GLFW, and fail on a headless machine.

:func:`gl_context_class` is the rule: the backend ``MUJOCO_GL`` names *now* (the one robosuite's contexts use) —
EGL for ``egl``, OSMesa for ``osmesa``, GLFW for ``glfw``, ``glx`` or an empty value — and
:func:`renderer_with_backend` makes a ``mujoco.Renderer`` with it. A backend that cannot render here (GLFW or GLX on
Linux with neither ``DISPLAY`` nor ``WAYLAND_DISPLAY``, or rendering disabled) is a one-line
:class:`~guapo_robosuite.errors.EnvStateError` that says what to set.

Two process-lifetime rules for EGL, where MuJoCo's own would print tracebacks or hang:

* **Exit.** MuJoCo's EGL module terminates its display at exit (``atexit``), before the garbage collector frees the
  renderers still alive, whose ``eglDestroyContext`` then fails with ``EGL_NOT_INITIALIZED`` ("Exception ignored"
  tracebacks). Every renderer made here is closed by an exit hook registered after MuJoCo's, so it runs first.
  robosuite's own EGL context (``robosuite.renderers.context.egl_context``) registers its own ``eglTerminate`` of the
  same display when robosuite first renders itself, which may be after this package's last renderer (stock ``Lift``
  beside PegInHole, as ``guapo dev bench env`` runs them); then the display is gone when the hook runs, and with it
  every context on it, so a close that fails with ``EGL_NOT_INITIALIZED`` is skipped (:func:`close_quietly`).
* **Fork.** A process forked from one that has initialised EGL inherits a display whose driver threads did not
  survive the fork: a new context in it blocks forever (``gymnasium.vector.AsyncVectorEnv``'s default ``fork``
  context, after its parent made an env that rendered). In such a child the first renderer raises an
  :class:`~guapo_robosuite.errors.EnvStateError` naming the ``spawn`` (or ``forkserver``) start method instead.
"""

from __future__ import annotations

import atexit
import os
import platform
import sys
import weakref
from collections.abc import Callable
from typing import Any

import mujoco
from mujoco.rendering.classic import gl_context as mujoco_gl_context

from guapo_robosuite.compat import forget_gl_context
from guapo_robosuite.errors import EnvStateError

#: ``MUJOCO_GL`` values that turn rendering off (MuJoCo's own list).
DISABLED = ("disable", "disabled", "off", "false", "0")
#: ``MUJOCO_GL`` values that mean GLFW (or GLX, which MuJoCo reaches through GLFW) and so need a display on Linux.
NEEDS_DISPLAY = ("", "glfw", "glx", "enable", "enabled", "on", "true", "1")

_live: weakref.WeakSet[Any] = weakref.WeakSet()
_close_hooks: list[Callable[[], None]] = []
_egl_in_parent = False  # this process was forked from one that had initialised EGL


def requested_backend() -> str:
    """``MUJOCO_GL`` as it is now, lower case and stripped (empty where unset)."""
    return os.environ.get("MUJOCO_GL", "").lower().strip()


def gl_context_class() -> Any:
    """The GL context class for ``MUJOCO_GL`` as it is now (see the module docstring), or an EnvStateError saying
    what to set where that backend cannot render here."""
    backend = requested_backend()
    if backend in DISABLED:
        raise EnvStateError(f"MUJOCO_GL={backend} turns rendering off, so PegInHole's cameras cannot render: "
                            "set MUJOCO_GL=egl (headless) or unset it before starting Python")
    if platform.system() != "Linux":
        return mujoco_gl_context.GLContext  # MuJoCo's choice (CGL on macOS, GLFW/WGL on Windows)
    if backend == "egl":
        from mujoco.egl import GLContext as EGLContext

        return EGLContext
    if backend == "osmesa":
        from mujoco.osmesa import GLContext as OSMesaContext

        return OSMesaContext
    if backend in NEEDS_DISPLAY and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        shown = f"MUJOCO_GL={backend}" if backend else "MUJOCO_GL unset (GLFW)"
        raise EnvStateError(f"{shown} needs a display and DISPLAY is not set: set MUJOCO_GL=egl (or osmesa) "
                            "before starting Python to render headless")
    from mujoco.glfw import GLContext as GLFWContext

    return GLFWContext


def renderer_with_backend(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` whose GL context is :func:`gl_context_class`'s, closed before MuJoCo's EGL display is
    terminated at exit. (``mujoco.Renderer`` reads its context class from MuJoCo's ``gl_context`` module when it is
    made; the class is put there for that call only.)"""
    context_class = gl_context_class()
    if requested_backend() == "egl":
        _refuse_inherited_egl()
    chosen = mujoco_gl_context.__dict__.get("GLContext")
    mujoco_gl_context.GLContext = context_class
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    finally:
        if chosen is None:
            del mujoco_gl_context.GLContext
        else:
            mujoco_gl_context.GLContext = chosen
    _live.add(renderer)
    register_exit_hook()
    return renderer


def register_exit_hook() -> None:
    """Close every live renderer at exit, before MuJoCo's EGL exit hook (exit hooks run last-registered first).

    MuJoCo registers its hook when it first initialises an EGL display, which may come after this module's first
    renderer (another backend's first, or a display made again); so the hook is moved to the end of the exit list at
    every renderer made (renderers are few: :mod:`~guapo_robosuite.environments.shared_renderers`)."""
    atexit.unregister(close_all_renderers)
    atexit.register(close_all_renderers)


def on_close_all(hook: Callable[[], None]) -> None:
    """Call ``hook`` first in :func:`close_all_renderers` (a pool that holds renderers forgets them there)."""
    _close_hooks.append(hook)


def close_all_renderers() -> None:
    """Close every renderer :func:`renderer_with_backend` made that is still alive (their GL contexts)."""
    for hook in _close_hooks:
        hook()
    for renderer in list(_live):
        close_quietly(renderer)
    _live.clear()


#: EGL's error code for a display that is not (or no longer) initialised.
EGL_NOT_INITIALIZED = 0x3001


def close_quietly(renderer: Any) -> None:
    """``renderer.close()``; where its EGL display was terminated already (the module docstring's exit rule) the
    context went with the display, so the renderer forgets it and frees the rest. Any other error is raised."""
    try:
        renderer.close()
    except Exception as exc:  # noqa: BLE001 - PyOpenGL's EGLError, raised by eglDestroyContext
        if getattr(exc, "err", None) != EGL_NOT_INITIALIZED:
            raise
        forget_gl_context(renderer)
        renderer.close()


def _refuse_inherited_egl() -> None:
    if _egl_in_parent:
        raise EnvStateError("this process was forked from one that had already rendered with EGL, and an EGL context "
                            "made after such a fork blocks forever: start the workers with the 'spawn' (or "
                            "'forkserver') method, e.g. gymnasium.vector.AsyncVectorEnv(fns, context='spawn')")


def _after_fork_in_child() -> None:
    global _egl_in_parent
    egl = sys.modules.get("mujoco.egl")
    robosuite_egl = sys.modules.get("robosuite.renderers.context.egl_context")
    if any(m is not None and getattr(m, "EGL_DISPLAY", None) is not None for m in (egl, robosuite_egl)):
        _egl_in_parent = True
    _live.clear()  # the parent's renderers are not this process's to close


os.register_at_fork(after_in_child=_after_fork_in_child)
