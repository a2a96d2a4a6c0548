"""The GL backend is a pure function of the environment, with one-line errors that say what to install."""
import subprocess
import sys

import numpy as np
import pytest

import sim_envs
from sim_envs.gl_backend import GLBackendError, select_backend
from sim_envs.render import BlankFrameError, check_frame


def _all_present(name):
    return f"/usr/lib/lib{name}.so"


def _only(*present):
    return lambda name: f"/usr/lib/lib{name}.so" if name in present else None


def test_egl_is_the_default():
    backend = select_backend({}, find_library=_all_present)
    assert backend.name == "egl" and not backend.explicit
    assert backend.environment == {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl"}


def test_osmesa_when_asked_for():
    assert select_backend({"MUJOCO_GL": "osmesa"}, find_library=_all_present).name == "osmesa"
    assert select_backend({"PYOPENGL_PLATFORM": "OSMesa"}, find_library=_all_present).name == "osmesa"
    assert select_backend({"VP2_GL": "osmesa", "MUJOCO_GL": "egl"}, find_library=_all_present).name == "osmesa"


def test_osmesa_when_egl_is_unavailable():
    assert select_backend({}, find_library=_only("OSMesa")).name == "osmesa"


def test_a_missing_library_names_the_debian_package():
    with pytest.raises(GLBackendError, match="apt-get install libosmesa6"):
        select_backend({"MUJOCO_GL": "osmesa"}, find_library=_only("EGL", "OpenGL"))
    with pytest.raises(GLBackendError, match="apt-get install libegl1 libegl-mesa0"):
        select_backend({}, find_library=_only())


def test_unknown_and_conflicting_names_are_refused():
    with pytest.raises(GLBackendError, match="valid choices: egl, osmesa"):
        select_backend({"MUJOCO_GL": "glfw"}, find_library=_all_present)
    with pytest.raises(GLBackendError, match="disagree"):
        select_backend({"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "osmesa"}, find_library=_all_present)


@pytest.mark.renders
def test_this_process_renders_with_the_selected_backend():
    import os

    import mujoco

    assert os.environ["MUJOCO_GL"] == os.environ["PYOPENGL_PLATFORM"] == sim_envs.GL_BACKEND.name
    expected_module = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa"}[sim_envs.GL_BACKEND.name]
    assert mujoco.GLContext.__module__ == expected_module


def test_importing_mujoco_first_without_a_backend_is_an_error():
    code = "import mujoco, sim_envs"
    env = {"PATH": "/usr/bin:/bin"}
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert result.returncode != 0
    assert "import sim_envs first" in result.stderr


@pytest.mark.renders
def test_a_single_colour_frame_raises():
    with pytest.raises(BlankFrameError, match="single colour"):
        check_frame(np.zeros((64, 64, 3), np.uint8))
    with pytest.raises(BlankFrameError):
        check_frame(np.full((64, 64, 3), 255, np.uint8))
    frame = np.zeros((64, 64, 3), np.uint8)
    frame[10, 10] = 1
    assert check_frame(frame) is frame
