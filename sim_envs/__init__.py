"""MuJoCo scenes of the VP² task families behind the Gymnasium API, rendered headless at 64×64.

Importing this package fixes the GL backend (see ``gl_backend``) before mujoco is imported, limits numpy's BLAS to
one thread in the processes it spawns, then registers the envs.
"""
import os

# numpy's OpenBLAS runs every LAPACK call, even on the push controller's 7×7 matrices, on a second thread that spins
# on the other core: with one simulator worker per core each halved its neighbour's speed (the push oracle's planning
# call 1.5× slower). Workers spawned from here on import numpy with one thread; the results are bit-identical, and a
# user's value stands.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from sim_envs.gl_backend import apply_backend  # noqa: E402

GL_BACKEND = apply_backend()

from sim_envs.registry import CANDIDATE_ENV_IDS, CORPUS_ENV_IDS, ENV_IDS, make, register_all  # noqa: E402

register_all()

__all__ = ["CANDIDATE_ENV_IDS", "CORPUS_ENV_IDS", "ENV_IDS", "GL_BACKEND", "make"]
