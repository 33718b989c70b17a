"""An outside agent, as a researcher would plug one in: a callable with the signature of algos.make."""

from stable_baselines3 import TD3


def make_agent(env, seed=0, **overrides):
    return TD3("MlpPolicy", env, seed=seed, **overrides)


def not_an_agent(env, seed=0, **overrides):
    return "oops"
