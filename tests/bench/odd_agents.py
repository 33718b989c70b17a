"""Outside agents that misbehave in the ways a harness must survive (used by the hardening tests)."""

import os
import time
from pathlib import Path

from algos import SAC


def hanging(env, seed=0, **overrides):
    """Trains forever: only --job-timeout ends it."""
    agent = SAC("MlpPolicy", env, seed=seed, **overrides)

    def learn(*args, **kwargs):
        while True:
            time.sleep(0.05)

    agent.learn = learn
    return agent


def gated(env, seed=0, **overrides):
    """Trains as SAC once the test opens its gate: while the file ``$CAPBENCH_TEST_GATE/closed`` exists,
    learn() waits (at most five minutes), so the run is busy for as long as the test needs it to be.
    Each agent writes its seed to ``$CAPBENCH_TEST_GATE/learned`` when it first trains (the harness calls
    learn() once per checkpoint chunk)."""
    gate = Path(os.environ["CAPBENCH_TEST_GATE"])
    agent = SAC("MlpPolicy", env, seed=seed, **overrides)
    train = agent.learn

    started = []

    def learn(*args, **kwargs):
        if not started:
            started.append(True)
            with open(gate / "learned", "a") as log:
                log.write(f"{seed}\n")
        deadline = time.monotonic() + 300
        while (gate / "closed").exists():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{gate / 'closed'} was never removed")
            time.sleep(0.05)
        return train(*args, **kwargs)

    agent.learn = learn
    return agent


class NaNActions(SAC):
    """Trains as SAC, then acts with NaN when evaluated: every evaluation episode is kept as failed, not scored."""

    def learn(self, *args, **kwargs):
        self._training = True  # SB3's collection acts through predict too: finite actions while training
        try:
            return super().learn(*args, **kwargs)
        finally:
            self._training = False

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        action, state = super().predict(observation, state, episode_start, deterministic)
        return (action if getattr(self, "_training", False) else action * float("nan")), state


def nan_actions(env, seed=0, **overrides):
    return NaNActions("MlpPolicy", env, seed=seed, **overrides)


def make_agent(env, seed=0, **overrides):
    return SAC("MlpPolicy", env, seed=seed, **overrides)


Make_agent = make_agent  # a second name whose job ids collide with make_agent's
