"""Adapters of the suite to other APIs: Gymnasium's single (``usv_mujoco.envs.gym``) and vector
(``usv_mujoco.envs.vector``) environments; ``usv_mujoco.gym`` is their import path."""
