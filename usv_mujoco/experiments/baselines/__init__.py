"""Reference scores of the learners RL users bring: Stable-Baselines3's PPO, A2C and DQN and
CleanRL's DQN (`agents.cleanrl_dqn`) on the ``Scaled`` ids of the three training tasks, over
seeds, evaluated on the paper's evaluation scenes (``usv-mujoco baselines``).

`plan` says what runs (budgets, the search, the seeds; no torch), `learners` trains one cell
(needs the ``sb3`` extra), `job` runs the search and the cells as resumable pieces, `tables`
and `plots` turn the shipped records (``assets/baselines/``) into the tables and figures.
"""
