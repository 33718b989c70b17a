"""The continuous N-chain of docs/paper.md section 4."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import domains
from domains.nchain import BETA_A, BETA_B, forward_probability


def run(env, action, seed=0):
    env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        _, r, terminated, truncated, _ = env.step(np.array([action], dtype=np.float32))
        total += r
        steps += 1
        if terminated or truncated:
            return total, steps, terminated


def test_empirical_forward_probability_matches_the_formula():
    h, a = 0.5, 0.2  # x = 0.6, p = 0.9 ** 12 = 0.2824
    env = domains.make("nchain", params={"hidden_values": [h] * 5}, seed=0)
    p = forward_probability(a, h)
    assert p == pytest.approx(0.9**12)
    n, moved = 20000, 0
    env.reset(seed=0)
    for _ in range(n):
        env.unwrapped.state = 0
        _, _, _, _, info = env.step(np.array([a], dtype=np.float32))
        moved += info["state"] == 1
    assert abs(moved / n - p) < 4 * np.sqrt(p * (1 - p) / n)


def test_perfect_play_ends_in_five_steps_with_return_minus_four():
    hidden = [0.2, 0.3, 0.25, 0.4, 0.35]
    env = domains.make("nchain", params={"hidden_values": hidden}, seed=0)
    env.reset(seed=0)
    total, steps = 0.0, 0
    for s in range(5):
        assert env.unwrapped.state == s
        _, r, terminated, truncated, _ = env.step(np.array([2 * hidden[s] - 1], dtype=np.float32))
        total += r
        steps += 1
    assert (steps, total, terminated, truncated) == (5, -4.0, True, False)


def test_useless_action_hits_the_100_step_cap():
    env = domains.make("nchain", seed=0)  # Beta(10, 25) values are far from x = 1
    total, steps, terminated = run(env, 1.0)
    assert (total, steps, terminated) == (-100.0, 100, False)


def test_observation_is_one_hot_state():
    env = domains.make("nchain", params={"hidden_values": [0.5] * 5}, seed=0)
    obs, _ = env.reset(seed=0)
    assert obs.tolist() == [1, 0, 0, 0, 0]
    obs, *_ = env.step(np.array([0.0], dtype=np.float32))  # x = h: certain to move
    assert obs.tolist() == [0, 1, 0, 0, 0]


def test_hidden_values_change_only_when_asked():
    env = domains.make("nchain", seed=3)
    _, info = env.reset()
    first = info["params"]["hidden_values"]
    for seed in (0, 1, 2):
        _, info = env.reset(seed=seed)
        assert info["params"]["hidden_values"] == first
    _, info = env.reset(options={"resample": True})
    assert info["params"]["hidden_values"] != first
    again = info["params"]["hidden_values"]
    assert env.reset()[1]["params"]["hidden_values"] == again
    drawn = env.unwrapped.resample(np.random.default_rng(0))
    assert env.reset()[1]["params"]["hidden_values"] == drawn.tolist()


def test_splits_redraw_hidden_values_from_the_shifted_beta():
    env = domains.make("nchain", split="extreme", seed=0)
    seen = []
    for _ in range(200):
        _, info = env.reset()
        assert 1.10 <= info["params"]["beta_a"] <= 1.25
        assert info["physics"]["beta_a"] == pytest.approx(BETA_A * info["params"]["beta_a"])
        assert info["physics"]["beta_b"] == pytest.approx(BETA_B * info["params"]["beta_b"])
        seen.append(info["physics"]["hidden_values"])
    seen = np.array(seen)
    assert len({tuple(h) for h in seen}) == len(seen)
    # Extreme moves the Beta's mean from 10/35 = 0.286 up to about 12/32 = 0.37.
    nominal_mean = BETA_A / (BETA_A + BETA_B)
    assert seen.mean() > nominal_mean + 0.05


def test_train_split_keeps_the_hidden_values():
    env = domains.make("nchain", split="train", seed=0)
    hidden = {tuple(env.reset()[1]["params"]["hidden_values"]) for _ in range(5)}
    assert len(hidden) == 1


@pytest.mark.parametrize(
    "params, match",
    [
        ({"hidden_values": [0.1, 0.2, 1.5, 0.1, 0.1]}, r"\[0, 1\]"),
        ({"hidden_values": [0.1, 0.2]}, "5 entries"),
        ({"hidden_values": [0.1, float("nan"), 0.1, 0.1, 0.1]}, "finite"),
        ({"beta_c": 1.0}, "unknown parameter 'beta_c'.*known: hidden_values, beta_a, beta_b"),
    ],
)
def test_bad_nchain_params(params, match):
    with pytest.raises(ValueError, match=match):
        domains.make("nchain", params=params)


@pytest.mark.parametrize("split", [None, "train", "random", "extreme"])
def test_check_env(split):
    check_env(domains.make("nchain", split=split, seed=0).unwrapped)
    check_env(domains.make("nchain", split=split, seed=0), skip_render_check=True)


def test_same_seed_same_chain():
    def hidden(seed):
        return domains.make("nchain", seed=seed).reset()[1]["params"]["hidden_values"]

    assert hidden(0) == hidden(0) != hidden(1)
