import os

import sim_envs  # noqa: F401  (fixes the GL backend before anything imports mujoco)

# the OSMesa pass checks each renderer once per env family (a family's tasks share their scene code and renderer):
# its tests parametrized over benchmark envs or their task files keep only these
OSMESA_ENV_IDS = {"vp2/RobosuitePush-v1", "vp2/RobosuitePush-v2", "vp2/RoboDesk-PushRed-v1",
                  "vp2/RoboDesk-FlatBlockOffTable-v2", "vp2/MetaWorld-Push-v0"}


def _benchmark_env_of(item) -> str | None:
    params = getattr(item, "callspec", None)
    params = params.params if params is not None else {}
    if "env_id" in params:
        return params["env_id"]
    if str(params.get("path", "")).endswith(".hdf5"):  # a shipped task file, named after its env
        return "vp2/" + os.path.basename(params["path"])[:-len(".hdf5")]
    return None


def pytest_collection_modifyitems(config, items):
    """Under OSMesa (the second pass of scripts/test.sh, run with ``-m renders``), a test parametrized over the
    benchmark's envs runs for one env per family only."""
    if sim_envs.GL_BACKEND.name != "osmesa":
        return
    keep, drop = [], []
    for item in items:
        env_id = _benchmark_env_of(item)
        (drop if env_id and env_id.startswith("vp2/") and env_id not in OSMESA_ENV_IDS else keep).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep
