"""An outside agent that breaks on the pendulum: a job failure the harness must survive."""

from algos import SAC


def make_agent(env, seed=0, **overrides):
    if env.observation_space.shape[0] != 5:
        raise RuntimeError("this agent only knows the N-chain")
    return SAC("MlpPolicy", env, seed=seed, **overrides)
