import sim_envs  # noqa: F401  (fixes the GL backend before anything imports mujoco)
