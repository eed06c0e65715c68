"""Adapters of the suite to other APIs: Gymnasium (``usv_mujoco.envs.gym``)."""
