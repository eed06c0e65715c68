"""Adapters of the suite to other APIs: Gymnasium's single (``usv_mujoco.envs.gym``) and vector
(``usv_mujoco.envs.vector``) environments, whose import path is ``usv_mujoco.gym``, and an SB3
``VecEnv`` of the batch (``usv_mujoco.envs.sb3``, the ``sb3`` extra)."""
