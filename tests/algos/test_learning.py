"""All three agents, in both value-network forms, learn the N-chain in a few thousand steps.

The optimum returns -4 (5 steps); a uniformly random policy about -30; the useless action -100.
Seeded, with 64x64 networks and batch 64 to fit CI (35-42 s a run on one core, measured 2026-12-17;
evaluated every 250 steps, CLAC first reaches -10 or better at 1,250 steps, SAC at 2,000-2,250 and MIRL
at 2,000-2,250, ending at -7 / -8: the 3,000 steps have little to spare). The coefficient is 0.1
for all three: at the paper's 0.5, SAC's entropy bonus keeps it near-uniform for longer than
this budget (it learns by about 5,000 steps with the paper's network).
"""

import numpy as np
import pytest

import algos
import domains

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

STEPS = 3000
OPTIMUM, RANDOM_POLICY = -4.0, -30.0


def evaluate(agent, env, episodes=10):
    returns = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=1000 + episode)
        total, done = 0.0, False
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, r, terminated, truncated, _ = env.step(action)
            total += r
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


@pytest.mark.parametrize("value_network", [False, True], ids=["twin-target-critics", "value-network"])
@pytest.mark.parametrize("name", ["sac", "clac", "mirl"])
def test_learns_the_nchain(name, value_network):
    env = domains.make("nchain", seed=0)
    coef = {"ent_coef": 0.1} if name == "sac" else {"mut_inf_coef": 0.1}
    agent = algos.make(
        name, env, seed=0, value_network=value_network, policy_kwargs={"net_arch": [64, 64]}, batch_size=64, **coef
    )
    assert evaluate(agent, domains.make("nchain", seed=0)) < -50  # untrained: stuck
    agent.learn(STEPS)
    score = evaluate(agent, domains.make("nchain", seed=0))
    assert score >= -10.0, f"{name} (value_network={value_network}) returned {score} after {STEPS} steps"
