"""Compile the simulator's (and the replay buffer's) kernels once before the tests, so that the
pytest-xdist workers load them from numba's cache (beside the installed package) instead of each
compiling its own."""

import numpy as np

from agents.replay import SumTree
from usv_mujoco import VesselParams, simulate, suite
from usv_mujoco.world import orca

for _, task in suite.ALL_TASKS:
    env = suite.load("usv", task, task_kwargs={"random": 0})
    env.reset()
    env.step(2)
    batch = suite.load_batch("usv", task, 2, seeds=0)
    batch.reset()
    batch.step(np.array([2, 1]))
    batch.step(np.array([2]), env_ids=np.array([1]))
simulate(VesselParams.preset("otter"), (50.0, 60.0), 1.0)
orca.step(orca.Crowds(np.zeros((1, 2, 2)) + [[[0, 0], [3, 0]]], np.zeros((1, 2, 2)),
                      np.full(2, 0.5), np.ones(2), np.ones((1, 2, 2))),
          orca.OrcaSettings(0.2, 2.0, 5.0, 1))
tree = SumTree(4)  # the replay buffer's sum-tree kernels
tree.update(np.arange(2), np.ones(2))
tree.set(2, 1.0)
tree.find_prefixsum(np.array([0.5]))
print("kernels compiled")
