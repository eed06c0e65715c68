"""Generic discrete-action RL library (torch, numpy, dm_env; numba for the sum tree): PER-DDQN
and its ensembles.

Modules, in reading order: ``replay`` (sum tree, prioritised/uniform buffers), ``networks``,
``config`` (the DQN's hyperparameters), ``dqn`` (the learner: one seed's or several seeds'
agents as one batched computation, double-DQN target), ``policy`` (the policy interface),
``saved_policy`` (saving and verified loading), ``group`` (what a group acts and validates
with), ``ensemble`` (main agent choosing a sub-agent), ``voting`` (voting baselines), ``files``
(atomic writes, checked reads; standard library only), ``checkpoint`` (checkpoint files),
``episodes`` (the one episode engine every episode is played by), ``training`` (resumable
training of a group of learners, one or more, through it).
"""
