import numpy as np
import pytest
import torch as th

import domains

th.set_num_threads(1)


@pytest.fixture
def chain():
    """The N-chain with fixed hidden values: 5 one-hot states, one action."""
    return domains.make("nchain", params={"hidden_values": [0.2, 0.3, 0.25, 0.4, 0.35]}, seed=0)


def fill_buffer(agent, n=300, seed=0):
    """The same random transitions into an agent's replay buffer (independent of the agent)."""
    rng = np.random.default_rng(seed)
    dim = agent.observation_space.shape[0]
    for _ in range(n):
        s, s2 = rng.integers(dim), rng.integers(dim)
        obs, next_obs = np.eye(dim, dtype=np.float32)[[s]], np.eye(dim, dtype=np.float32)[[s2]]
        action = rng.uniform(-1, 1, (1, 1)).astype(np.float32)
        agent.replay_buffer.add(obs, next_obs, action, np.array([-1.0]), np.array([rng.random() < 0.1]), [{}])
