"""Adapters of the suite to other APIs: Gymnasium's ids and their registration
(``usv_mujoco.envs.registration``), its single (``usv_mujoco.envs.gym_env``) and vector
(``usv_mujoco.envs.vector``) environments, all three reached through the public import path
``usv_mujoco.gym``, and an SB3 ``VecEnv`` of the batch (``usv_mujoco.envs.sb3``, the ``sb3``
extra)."""
