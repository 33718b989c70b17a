"""Scores against values computed by hand on fixed arrays."""

import math

import numpy as np
import pytest

from bench.results import scoring


def episodes(domain, agent, split, per_seed):
    return [
        {"domain": domain, "agent": agent, "split": split, "seed": seed, "return": r}
        for seed, returns in enumerate(per_seed)
        for r in returns
    ]


def test_iqm_is_the_mean_of_the_middle_half():
    # 8 values: drop the 2 lowest and 2 highest, average the middle 4
    assert scoring.iqm([10, 1, 7, 3, 100, 5, -50, 4]) == pytest.approx((3 + 4 + 5 + 7) / 4)


def test_bootstrap_ci_by_hand():
    x = np.array([1.0, 2.0, 3.0, 10.0])
    low, high = scoring.bootstrap_ci(x, statistic=np.mean, reps=1000, seed=0)
    rng = np.random.default_rng(0)
    means = x[rng.integers(0, 4, size=(1000, 4))].mean(axis=1)
    assert (low, high) == (np.quantile(means, 0.025), np.quantile(means, 0.975))
    assert 1.0 <= low < x.mean() < high <= 10.0
    assert scoring.bootstrap_ci([5.0]) == (5.0, 5.0)


def test_probability_of_improvement_by_hand():
    # pairs: (3>1, 3>2, 3=3) and (1=1, 1<2, 1<3) -> (1 + 1 + .5 + .5 + 0 + 0) / 6
    assert scoring.probability_of_improvement([3, 1], [1, 2, 3]) == pytest.approx(3 / 6)


def test_scores_mean_std_gap():
    data = (
        episodes("d", "clac", "train", [[10, 12], [14, 16]])  # seed means 11, 15
        + episodes("d", "clac", "random", [[8, 10], [12, 10]])  # seed means 9, 11
        + episodes("d", "sac", "train", [[20], [20]])
    )
    s = scoring.scores(data)
    train, rand = s["d"]["clac"]["train"], s["d"]["clac"]["random"]
    assert train["mean"] == 13 and train["std"] == pytest.approx(math.sqrt(8))  # ddof 1: ((11-13)^2+(15-13)^2)/1
    assert rand["mean"] == 10 and rand["std"] == pytest.approx(math.sqrt(2))
    assert rand["gap"] == 3 and train["gap"] == 0
    assert rand["n_seeds"] == 2
    assert list(s["d"]["clac"]) == ["train", "random"]
    assert s["d"]["sac"]["train"]["std"] == 0.0
    assert scoring.improvements(data)["d"]["train"] == {"sac": 0.0}


def test_a_task_on_several_engines_is_compared_side_by_side():
    from bench.results.report import engines_side_by_side

    def cell(mean, std=1.0):
        return {"mean": mean, "std": std, "iqm": mean, "ci_low": mean, "ci_high": mean, "gap": 0.0, "n_seeds": 2}

    table = {
        "pybullet/ant": {"clac": {"train": cell(2000.0), "extreme": cell(1500.0)}},
        "dmc/ant": {"clac": {"train": cell(400.0), "extreme": cell(380.0)}, "sac": {"train": cell(-5.0)}},
        "mujoco/double_pendulum": {"clac": {"train": cell(9000.0)}},  # one engine only: no comparison
    }
    lines = engines_side_by_side(table)
    assert "## Engines side by side" in lines
    assert "### ant" in lines and "### double_pendulum" not in lines
    assert "| agent | split | pybullet/ant | dmc/ant |" in lines
    assert "| clac | extreme | 1500.00 +- 1.00 (0.75) | 380.00 +- 1.00 (0.95) |" in lines
    assert "| sac | train | - | -5.00 +- 1.00 |" in lines  # no ratio to a non-positive train mean
    assert engines_side_by_side({"pybullet/ant": table["pybullet/ant"]}) == []


def test_paired_improvement_compares_seed_with_seed():
    clac, sac = {0: 1.0, 1: 5.0, 2: 3.0}, {0: 0.0, 1: 6.0, 2: 3.0}
    assert scoring.paired_probability_of_improvement(clac, sac) == pytest.approx((1 + 0 + 0.5) / 3)
    # over all pairs the same numbers say something else: 1 > 0; 5 > 0, 3; 3 > 0, = 3
    assert scoring.probability_of_improvement(list(clac.values()), list(sac.values())) == pytest.approx(4.5 / 9)
    assert math.isnan(scoring.paired_probability_of_improvement({0: 1.0}, {1: 2.0}))  # no common seed


def test_one_spread_convention_for_tables_and_curve_bands():
    y = np.array([[1.0, 2.0, np.nan], [3.0, np.nan, np.nan], [5.0, 4.0, 7.0]])
    np.testing.assert_allclose(scoring.seed_std(y), [np.std([1, 3, 5], ddof=1), np.std([2, 4], ddof=1), 0.0])
    assert scoring.summarise({0: 1.0, 1: 3.0, 2: 5.0}, None)["std"] == pytest.approx(scoring.seed_std(y)[0])


def test_cvar_is_the_mean_of_the_lowest_tenth_by_hand():
    returns = list(range(50, 0, -1))  # 50 returns, 1..50: the lowest 10% are 1..5
    assert scoring.cvar(returns) == pytest.approx(3.0)
    assert scoring.cvar([7.0, 2.0, 9.0]) == 2.0  # ceil(0.3) = 1: the worst
    assert scoring.cvar(list(range(1, 21)), 0.25) == pytest.approx(3.0)  # ceil(5) lowest of 20: 1..5
    with pytest.raises(ValueError):
        scoring.cvar([])


def test_worst_case_and_cvar_are_per_seed_then_across_seeds():
    # seed 0: worst 1, lowest 10% of 10 draws = the worst; seed 1: worst -5; seed 2: worst 4
    per_seed = {0: [1.0, *[10.0] * 9], 1: [-5.0, *[20.0] * 9], 2: [4.0, *[30.0] * 9]}
    tails = scoring.tail_scores(per_seed)
    assert tails["worst"] == pytest.approx(0.0) and tails["cvar10"] == pytest.approx(0.0)  # (1 - 5 + 4) / 3
    rng = np.random.default_rng(0)  # the bootstrap of the mean of [1, -5, 4] over seeds, by hand
    means = np.array([1.0, -5.0, 4.0])[rng.integers(0, 3, size=(scoring.BOOTSTRAP_REPS, 3))].mean(axis=1)
    assert (tails["worst_ci_low"], tails["worst_ci_high"]) == (np.quantile(means, 0.025), np.quantile(means, 0.975))
    # 20 draws: the CVaR averages a seed's two lowest, not its single worst
    assert scoring.tail_scores({0: [0.0, 2.0, *[9.0] * 18]})["cvar10"] == 1.0
    # the mean of a seed's returns would hide the failure: 1 failure in 10 is the whole tail
    rows = episodes("d", "a", "extreme", [[100.0] * 9 + [-900.0], [100.0] * 10])
    cell = scoring.scores(rows)["d"]["a"]["extreme"]
    assert cell["mean"] == pytest.approx(50.0) and cell["worst"] == pytest.approx(-400.0)


def test_the_vectorised_bootstrap_equals_the_one_resample_at_a_time():
    from scipy import stats

    x = np.random.default_rng(3).normal(size=17) * 100
    rng = np.random.default_rng(0)
    one_by_one = [stats.trim_mean(s, 0.25) for s in x[rng.integers(0, 17, size=(scoring.BOOTSTRAP_REPS, 17))]]
    expected = (np.quantile(one_by_one, 0.025), np.quantile(one_by_one, 0.975))
    assert scoring.bootstrap_ci(x) == pytest.approx(expected, rel=1e-12)


def test_an_interval_is_printed_to_the_digits_its_monte_carlo_error_supports():
    """The digit a board prints last is one the bootstrap's own noise does not change at random: printed at
    the chosen decimals, intervals from 20 further generator seeds spread over a few units of the last digit;
    one digit finer, they spread over tens of units (noise printed as data)."""
    x = np.random.default_rng(3).normal(7000.0, 1200.0, size=20)  # the paper pendulum's scale: 20 seeds
    error = scoring.interval_mc_error(x)
    decimals = scoring.error_decimals(error, finest=1)
    assert 10 <= error < 100 and decimals == -1  # tens
    ends = np.array([scoring.bootstrap_ci(x, seed=k) for k in range(1, 21)])

    def spread(at: int) -> float:  # of the printed low end, in units of its last digit
        printed = np.array([float(scoring.rounded(v, at)) for v in ends[:, 0]])
        return float((printed.max() - printed.min()) / 10.0**-at)

    assert spread(decimals) <= 30 < spread(decimals + 1)
    assert scoring.rounded(5781.7, -1) == "5780" and scoring.rounded(5781.7, -2) == "5800"
    assert scoring.rounded(387.83, 1) == "387.8"
    # a small, tight interval keeps its decimal; an exact one (two seeds: its percentiles are the values) too
    tight = np.linspace(380, 390, 20)
    assert scoring.error_decimals(scoring.interval_mc_error(tight), finest=1) == 1
    assert scoring.interval_mc_error(tight[:2]) < 1e-9 and scoring.error_decimals(0.0, finest=1) == 1
    assert scoring.interval_mc_error([5.0]) == 0.0
    assert scoring.error_decimals(0.004) == 2  # never finer than asked
