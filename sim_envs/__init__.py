"""MuJoCo scenes of the VP² task families behind the Gymnasium API, rendered headless at 64×64.

Importing this package fixes the GL backend (see ``gl_backend``) before mujoco is imported, then registers the envs.
"""
from sim_envs.gl_backend import apply_backend

GL_BACKEND = apply_backend()

from sim_envs.registry import CORPUS_ENV_IDS, ENV_IDS, make, register_all  # noqa: E402

register_all()

__all__ = ["CORPUS_ENV_IDS", "ENV_IDS", "GL_BACKEND", "make"]
