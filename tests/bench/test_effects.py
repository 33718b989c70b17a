"""Which parameter hurts: the per-seed regression against returns built from a known response."""

import math

import numpy as np
import pytest

from bench.results import effects, scoring


def draws(response, seeds=4, n=60, params=("mass", "force"), split="extreme"):
    """Every seed on the same ``n`` draws (one frozen manifest), as a run evaluates them."""
    rng = np.random.default_rng(0)
    manifest = [{p: float(rng.uniform(0.9, 1.1)) for p in params} for _ in range(n)]
    return [
        {
            "domain": "d",
            "agent": "a",
            "split": split,
            "seed": seed,
            "idx": idx,
            "params": {**factors, "hidden_values": [0.1, 0.2]},  # a vector: not a factor
            "return": response(seed, idx, factors),
        }
        for seed in range(seeds)
        for idx, factors in enumerate(manifest)
    ]


def test_a_known_response_is_read_back_per_ten_percent():
    # return = 100 + seed + 50 ln(mass) - 300 ln(force): mass helps upward, force hurts upward
    def response(seed, idx, f):
        return 100 + seed + 50 * math.log(f["mass"]) - 300 * math.log(f["force"])

    found = effects.effects(draws(response))["d"]["a"]
    assert found["seeds"] == 4 and found["draws"] == 60
    assert set(found["parameters"]) == {"mass", "force"}  # the vector parameter is not regressed
    mass, force = found["parameters"]["mass"]["1.1"], found["parameters"]["force"]["1.1"]
    assert mass["mean"] == pytest.approx(50 * math.log(1.1), abs=1e-8)
    assert force["mean"] == pytest.approx(-300 * math.log(1.1), abs=1e-8)
    # exact in every seed and on every resample of the draws: no uncertainty left
    assert force["ci_low"] == pytest.approx(force["mean"], abs=1e-6)
    assert force["ci_high"] == pytest.approx(force["mean"], abs=1e-6)
    table = "\n".join(effects.markdown({"d": {"a": found}}))
    assert "| mass | +4.8 [+4.8, +4.8] |" in table and "4 seeds on the same 60 draws" in table


def test_effects_are_pooled_across_seeds_with_a_bootstrap_interval():
    slopes = [10.0, 20.0, 30.0, 40.0]  # seed s: return = slopes[s] * ln(mass)

    found = effects.effects(draws(lambda s, i, f: slopes[s] * math.log(f["mass"]), params=("mass",)))["d"]["a"]
    cell = found["parameters"]["mass"]["1.1"]
    per_seed = np.array(slopes) * math.log(1.1)
    assert cell["mean"] == pytest.approx(per_seed.mean())
    assert per_seed.min() <= cell["ci_low"] < cell["mean"] < cell["ci_high"] <= per_seed.max()


def test_a_draw_that_is_hard_for_every_seed_widens_the_interval_instead_of_becoming_an_effect():
    """Returns that depend on the draw alone (its start state, say), the same for every seed, and not on the
    factors: every seed's fit finds the same spurious slope. Over seeds alone that slope would look certain
    (a zero-width interval); resampling the draws too shows it is noise."""
    luck = np.random.default_rng(1).choice([1000.0, 9000.0], size=60, p=[0.2, 0.8])  # bimodal, as the pendulum

    found = effects.effects(draws(lambda s, i, f: luck[i], params=("mass",)))["d"]["a"]
    cell = found["parameters"]["mass"]["1.1"]
    per_seed = [cell["mean"]] * 4  # every seed fits the same slope
    assert scoring.bootstrap_ci(per_seed, statistic=np.mean) == pytest.approx((cell["mean"], cell["mean"]))
    assert cell["ci_low"] < 0 < cell["ci_high"]  # no effect claimed
    assert cell["ci_high"] - cell["ci_low"] > abs(cell["mean"])


def test_only_the_draws_every_seed_has_are_regressed():
    rows = draws(lambda s, i, f: 200 * math.log(f["mass"]), params=("mass",))
    rows = [r for r in rows if not (r["seed"] == 2 and r["idx"] < 5)]  # seed 2 lost five episodes
    rows[10]["return"] = None  # and seed 0's episode on draw 10 failed
    found = effects.effects(rows)["d"]["a"]
    assert found["draws"] == 54 and found["seeds"] == 4
    assert found["parameters"]["mass"]["1.1"]["mean"] == pytest.approx(200 * math.log(1.1))


def test_too_few_draws_other_draws_and_nothing_varying_are_skipped_with_the_reason():
    few = effects.effects(draws(lambda s, i, f: 1.0, n=5))["d"]["a"]
    assert "5 random and extreme draws shared by its seeds" in few["skipped"] and "at least 6" in few["skipped"]
    train_only = draws(lambda s, i, f: 1.0, split="train")
    assert effects.effects(train_only) == {}  # train draws are the nominal point: never regressed
    flat = draws(lambda s, i, f: 1.0)
    for row in flat:
        row["params"] = {"mass": 1.0}
    assert "no scalar factor varies" in effects.effects(flat)["d"]["a"]["skipped"]
    assert "Not fitted" in "\n".join(effects.markdown(effects.effects(flat)))
    other = draws(lambda s, i, f: 1.0)
    other[0]["params"] = {**other[0]["params"], "mass": 1.05}  # seed 0's first draw is not the others'
    assert "different draws" in effects.effects(other)["d"]["a"]["skipped"]


def test_each_resample_is_the_mean_of_the_resampled_seeds_own_fits():
    # the interval is solved for all resamples at once; it must equal refitting every resampled seed on the
    # resampled draws and averaging their effects, resample by resample
    rng = np.random.default_rng(3)
    factors = np.exp(rng.uniform(-0.1, 0.1, (30, 3)))
    returns = rng.normal(0.0, 1.0, (30, 6))
    seeds, (picked,) = scoring.two_way_resamples(6, [30], reps=50)
    by_hand = np.array(
        [
            effects.shift_effects(effects.fit(returns[np.ix_(picked[k], seeds[k])], factors[picked[k]])).mean(-1)
            for k in range(50)
        ]
    )
    low, high = effects.two_way_ci(returns, factors, reps=50)
    np.testing.assert_allclose(low, np.quantile(by_hand, 0.025, axis=0))
    np.testing.assert_allclose(high, np.quantile(by_hand, 0.975, axis=0))
