"""Offscreen frames of a MuJoCo model from a fixed camera, on the first OpenGL backend that works.

MuJoCo's own `mujoco.Renderer` and dm_control's `Physics.render` pick their GL backend once, at
import, from ``MUJOCO_GL`` (GLFW when unset), so on a headless machine without ``MUJOCO_GL=egl``
they fail. `OffscreenRenderer` tries ``MUJOCO_GL``'s backend if set, else GLFW (with a display),
EGL and OSMesa in turn, and renders with MuJoCo's ``mjr_*`` functions.
"""

from __future__ import annotations

import importlib
import os
import platform
import warnings

import mujoco
import numpy as np

_DISABLED = ("disable", "disabled", "off", "false", "0")
_AUTO = ("", "enable", "enabled", "on", "true", "1")
_ALIASES = {"egl": "egl", "osmesa": "osmesa", "glfw": "glfw", "glx": "glfw", "cgl": "cgl"}
_HELP = (
    "Rendering needs an OpenGL backend: on headless Linux EGL (Debian/Ubuntu packages libegl1 "
    "libegl-mesa0 libgl1-mesa-dri, or the NVIDIA driver) or OSMesa (package libosmesa6). "
    "MUJOCO_GL=egl, osmesa or glfw picks one (set it before mujoco is first imported, with "
    "PYOPENGL_PLATFORM unset or equal); unset, glfw (with a display), egl and osmesa are tried."
)


def _backends() -> list[str]:
    """GL backends to try, in order: MUJOCO_GL's if set, else those the platform may have."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen in _DISABLED:
        raise RuntimeError(f"rendering is disabled by MUJOCO_GL={chosen!r}. {_HELP}")
    if chosen not in _AUTO:
        if chosen not in _ALIASES:
            raise RuntimeError(f"unsupported MUJOCO_GL={chosen!r}. {_HELP}")
        return [_ALIASES[chosen]]
    system = platform.system()
    if system == "Darwin":
        return ["cgl", "glfw"]
    if system != "Linux":
        return ["glfw"]
    has_display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return (["glfw"] if has_display else []) + ["egl", "osmesa"]


def _check_glfw_context() -> None:
    """Raise unless a GLFW context is current.

    MuJoCo must not be asked for a render context without a current GL context: the failed
    call leaves it unable to create one later in the process, on any backend.
    """
    import glfw

    if not glfw.get_current_context():
        raise RuntimeError("GLFW could not open a window (no usable display)")


class OffscreenRenderer:
    """MuJoCo's offscreen renderer from a fixed camera, on the first GL backend that works."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, camera: str) -> None:
        camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if camera_id < 0:
            raise ValueError(f"the model has no camera {camera!r}")
        self._model = model
        self._gl, self._context, self.backend = self._create_context(model, width, height)
        self._scene = mujoco.MjvScene(model, maxgeom=1000)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = camera_id
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)

    @staticmethod
    def _create_context(model: mujoco.MjModel, width: int, height: int):
        failures = []
        for backend in _backends():
            gl = None
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # GLFW warns when it finds no display
                    gl = importlib.import_module(f"mujoco.{backend}").GLContext(width, height)
                    gl.make_current()
                    if backend == "glfw":
                        _check_glfw_context()
                    context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
                mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, context)
                return gl, context, backend
            except Exception as err:  # noqa: BLE001 - each backend fails in its own way
                failures.append(f"{backend}: {type(err).__name__}: {err}")
                if gl is not None:
                    gl.free()
        tried = "; ".join(failures) or "none"
        raise RuntimeError(f"no OpenGL context could be created (tried {tried}). {_HELP}")

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """A fresh (height, width, 3) uint8 frame of ``data``."""
        self._gl.make_current()
        mujoco.mjv_updateScene(
            self._model, data, self._option, None, self._camera,
            mujoco.mjtCatBit.mjCAT_ALL, self._scene,
        )
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._rect, self._context)
        return np.flipud(self._pixels).copy()

    def close(self) -> None:
        """Free the GL resources."""
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._context = None
            self._gl.free()
