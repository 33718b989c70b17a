"""Which parameter hurts: the per-seed regression against returns built from a known response."""

import math

import numpy as np
import pytest

from bench import effects


def draws(response, seeds=4, n=60, params=("mass", "force"), split="extreme"):
    rng = np.random.default_rng(0)
    rows = []
    for seed in range(seeds):
        for idx in range(n):
            factors = {p: float(rng.uniform(0.9, 1.1)) for p in params}
            rows.append(
                {
                    "domain": "d",
                    "agent": "a",
                    "split": split,
                    "seed": seed,
                    "idx": idx,
                    "params": {**factors, "hidden_values": [0.1, 0.2]},  # a vector: not a factor
                    "return": response(seed, factors),
                }
            )
    return rows


def test_a_known_response_is_read_back_at_minus_and_plus_ten_percent():
    # return = 100 + 50 ln(mass) - 2000 ln(force)^2: mass helps upward, force hurts both ways
    def response(seed, f):
        return 100 + seed + 50 * math.log(f["mass"]) - 2000 * math.log(f["force"]) ** 2

    found = effects.effects(draws(response))["d"]["a"]
    assert found["seeds"] == 4 and found["episodes_per_seed"] == 60
    assert set(found["parameters"]) == {"mass", "force"}  # the vector parameter is not regressed
    mass, force = found["parameters"]["mass"], found["parameters"]["force"]
    assert mass["0.9"]["mean"] == pytest.approx(50 * math.log(0.9), abs=1e-8)
    assert mass["1.1"]["mean"] == pytest.approx(50 * math.log(1.1), abs=1e-8)
    assert force["0.9"]["mean"] == pytest.approx(-2000 * math.log(0.9) ** 2, abs=1e-8)
    assert force["1.1"]["mean"] == pytest.approx(-2000 * math.log(1.1) ** 2, abs=1e-8)
    assert force["1.1"]["ci_low"] == pytest.approx(force["1.1"]["ci_high"], abs=1e-8)  # the same in every seed


def test_effects_are_pooled_across_seeds_with_a_bootstrap_interval():
    slopes = [10.0, 20.0, 30.0, 40.0]  # seed s: return = slopes[s] * ln(mass)

    found = effects.effects(draws(lambda s, f: slopes[s] * math.log(f["mass"]), params=("mass",)))["d"]["a"]
    cell = found["parameters"]["mass"]["1.1"]
    per_seed = np.array(slopes) * math.log(1.1)
    assert cell["mean"] == pytest.approx(per_seed.mean())
    assert per_seed.min() <= cell["ci_low"] < cell["mean"] < cell["ci_high"] <= per_seed.max()


def test_too_few_draws_and_nothing_varying_are_skipped_with_the_reason():
    few = effects.effects(draws(lambda s, f: 1.0, n=5))["d"]["a"]
    assert "5 random and extreme draws per seed" in few["skipped"] and "at least 10" in few["skipped"]
    train_only = draws(lambda s, f: 1.0, split="train")
    assert effects.effects(train_only) == {}  # train draws are the nominal point: never regressed
    flat = draws(lambda s, f: 1.0)
    for row in flat:
        row["params"] = {"mass": 1.0}
    assert "no scalar factor varies" in effects.effects(flat)["d"]["a"]["skipped"]
    assert "Not fitted" in "\n".join(effects.markdown(effects.effects(flat)))
