"""Headless OpenGL backend selection for MuJoCo rendering.

MuJoCo reads ``MUJOCO_GL`` once, when it is first imported, and PyOpenGL reads ``PYOPENGL_PLATFORM``; the two must name
the same platform or the first render fails with an opaque context error. ``select_backend`` is a pure function of the
environment variables, and ``apply_backend`` writes its choice back before anything imports mujoco.
"""
from __future__ import annotations

import ctypes.util
import os
import sys
from dataclasses import dataclass
from typing import Mapping

VALID_BACKENDS = ("egl", "osmesa")

# The shared library each backend loads, and the Debian package that ships it.
_REQUIRED_LIBRARIES = {
    "egl": (("EGL", "libegl1"), ("OpenGL", "libopengl0")),
    "osmesa": (("OSMesa", "libosmesa6"),),
}


class GLBackendError(RuntimeError):
    """The requested rendering backend is unknown or its libraries are missing."""


@dataclass(frozen=True)
class GLBackend:
    name: str  # "egl" or "osmesa"
    explicit: bool  # True when the user asked for it, False when it was the default

    @property
    def environment(self) -> dict[str, str]:
        return {"MUJOCO_GL": self.name, "PYOPENGL_PLATFORM": self.name}


def _requested_name(environ: Mapping[str, str]) -> str | None:
    """The backend named by VP2_GL, MUJOCO_GL or PYOPENGL_PLATFORM (first set wins), lower-cased."""
    for variable in ("VP2_GL", "MUJOCO_GL", "PYOPENGL_PLATFORM"):
        value = environ.get(variable, "").strip().lower()
        if value:
            if value not in VALID_BACKENDS:
                raise GLBackendError(
                    f"{variable}={environ[variable]!r} is not a headless backend; valid choices: {', '.join(VALID_BACKENDS)}"
                )
            return value
    return None


def missing_libraries(name: str, find_library=ctypes.util.find_library) -> list[tuple[str, str]]:
    """(library, Debian package) pairs that ``name`` needs and this machine lacks."""
    return [(lib, pkg) for lib, pkg in _REQUIRED_LIBRARIES[name] if find_library(lib) is None]


def select_backend(environ: Mapping[str, str], find_library=ctypes.util.find_library) -> GLBackend:
    """Pick the backend: the one asked for, else EGL, else OSMesa when EGL's libraries are missing.

    Conflicting ``MUJOCO_GL`` and ``PYOPENGL_PLATFORM`` values are an error rather than a silent pick.
    """
    mujoco_gl = environ.get("MUJOCO_GL", "").strip().lower()
    pyopengl = environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if mujoco_gl and pyopengl and mujoco_gl != pyopengl and "VP2_GL" not in environ:
        raise GLBackendError(
            f"MUJOCO_GL={mujoco_gl!r} and PYOPENGL_PLATFORM={pyopengl!r} disagree; set both to one of: {', '.join(VALID_BACKENDS)}"
        )
    requested = _requested_name(environ)
    if requested is not None:
        missing = missing_libraries(requested, find_library)
        if missing:
            packages = " ".join(pkg for _, pkg in missing)
            raise GLBackendError(
                f"GL backend {requested!r} needs lib{missing[0][0]}; install it with: apt-get install {packages}"
            )
        return GLBackend(requested, explicit=True)
    for name in VALID_BACKENDS:
        if not missing_libraries(name, find_library):
            return GLBackend(name, explicit=False)
    raise GLBackendError(
        "no headless GL backend found; install one with: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 libosmesa6"
    )


def apply_backend(environ=os.environ) -> GLBackend:
    """Select the backend and export it; refuses to change it once mujoco is imported with another one."""
    backend = select_backend(environ)
    if "mujoco" in sys.modules and environ.get("MUJOCO_GL", "").lower() != backend.name:
        raise GLBackendError(
            f"mujoco was imported with MUJOCO_GL={environ.get('MUJOCO_GL', '')!r} before sim_envs chose "
            f"{backend.name!r}; import sim_envs first, or set MUJOCO_GL={backend.name} before importing mujoco"
        )
    environ.update(backend.environment)
    # Mesa's software rasteriser (llvmpipe) hands each frame to its own threads, one per core: at 64x64 that handoff
    # costs more than it saves (a robosuite render 5.0 ms with them, 3.8 ms in the calling thread), and the oracle's
    # workers, one per core, each bring their own. A GPU driver ignores the variable; a user's value stands.
    environ.setdefault("LP_NUM_THREADS", "0")
    return backend
