"""Aggregates across a board's domains: rliable's probability of improvement and performance profiles, and who takes
part in them."""

from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from bench.boards import aggregates, schema, tables
from bench.results import analysis, scoring

BOARDS = Path(__file__).resolve().parents[2] / "leaderboards"


def test_the_probability_of_improvement_across_tasks_by_hand():
    """Per task the Mann-Whitney statistic over all run pairs (ties half), then the mean over tasks."""
    always, never = ([1.0, 2.0], [0.0, 0.0]), ([0.0, 0.0], [1.0, 1.0])
    estimate, low, high = scoring.aggregate_probability_of_improvement([always, never])
    assert estimate == 0.5 and low <= 0.5 <= high
    assert scoring.aggregate_probability_of_improvement([always, always])[:3] == (1.0, 1.0, 1.0)  # no resample helps Y
    rng = np.random.default_rng(0)
    tasks = [(rng.normal(1, 1, 20), rng.normal(0, 1, 15)), (rng.normal(0, 5, 10), rng.normal(0, 5, 10))]
    mann_whitney = [stats.mannwhitneyu(x, y).statistic / (len(x) * len(y)) for x, y in tasks]
    estimate, low, high = scoring.aggregate_probability_of_improvement(tasks)
    assert estimate == pytest.approx(np.mean(mann_whitney)) and low < estimate < high
    # stratified: each task's runs resampled within it, so a task with a clear winner keeps its weight
    again = scoring.aggregate_probability_of_improvement(tasks, seed=1)
    assert again[0] == estimate and again[1:] != (low, high)


@pytest.fixture(scope="module")
def cross_sim():
    read = {}
    for agent in ("clac", "sac", "mirl"):
        for engine in ("pybullet", "mujoco", "dmc"):
            name = f"{agent}-{engine}-fp32"
            read[name] = schema.Entry.model_validate_json((BOARDS / "cross-sim" / f"{name}.json").read_text())
    return read


def test_a_board_of_several_domains_aggregates_each_pair_over_the_domains_someone_learned_on(cross_sim):
    ((kind, chosen),) = aggregates.groups(cross_sim)  # one protocol, trainer and precision
    assert kind == "population, fp32" and sorted(chosen) == [
        "dmc/double_pendulum",
        "mujoco/double_pendulum",
        "pybullet/double_pendulum",
    ]
    rows = aggregates.improvement_rows(chosen)
    assert [(r["x"], r["y"]) for r in rows] == [("clac", "mirl"), ("clac", "sac"), ("mirl", "sac")]  # CLAC first
    for r in rows:  # no seed of any agent balances dm_control's pendulum at this budget: left out, and named
        assert r["domains"] == ["mujoco/double_pendulum", "pybullet/double_pendulum"]
        assert r["left_out"] == ["dmc/double_pendulum"]
    clac_sac = rows[1]["splits"]["extreme"]
    by_hand = np.mean(
        [
            scoring.probability_of_improvement(
                list(schema.ranked(chosen[d]["clac"][1])[0][d]["extreme"].values()),
                list(schema.ranked(chosen[d]["sac"][1])[0][d]["extreme"].values()),
            )
            for d in ("mujoco/double_pendulum", "pybullet/double_pendulum")
        ]
    )
    assert clac_sac[0] == pytest.approx(by_hand) and clac_sac[1] < clac_sac[0] < clac_sac[2]
    lines = aggregates.markdown(aggregates.section(kind, chosen), tables.md)
    assert lines[0] == "## Across domains: probability of improvement (population, fp32)"
    row = next(line for line in lines if line.startswith("| clac vs sac |"))
    assert f"{clac_sac[0]:.2f} [{clac_sac[1]:.2f}, {clac_sac[2]:.2f}]" in row
    assert row.endswith("| dmc/double_pendulum (no one learned) |")


def test_no_aggregate_from_one_domain_nor_across_protocols(cross_sim):
    """Entries of one domain give no aggregate; two protocol versions are two groups, never mixed."""
    one = {n: e for n, e in cross_sim.items() if "pybullet" in n}
    assert aggregates.groups(one) == []
    paired = schema.Entry.model_validate_json((BOARDS / "cross-sim" / "sac-pybullet-fp32-paired.json").read_text())
    assert schema.entry_version(paired) != schema.entry_version(cross_sim["sac-pybullet-fp32"])
    found = aggregates.groups({**cross_sim, "sac-pybullet-fp32-paired": paired})
    assert len(found) == 1 and all("sac-pybullet-fp32-paired" not in str(c) for _, c in found)  # alone in its own


def test_a_performance_profile_by_hand():
    """Per task the fraction of runs above each threshold, then the mean over tasks; a task whose runs are all
    alike has no bootstrap spread, so a band is as wide as the tasks that vary make it."""
    tasks = [[0.2, 0.6, 1.0], [0.95, 0.95]]
    profile, low, high = scoring.performance_profile(tasks, (0.0, 0.5, 0.9, 1.0))
    assert profile == pytest.approx([1.0, (2 / 3 + 1) / 2, (1 / 3 + 1) / 2, 0.0])
    assert np.all(low <= profile) and np.all(profile <= high) and low[0] == high[0] == 1.0 and high[3] == 0.0
    assert low[1] < profile[1] < high[1]  # the first task's runs vary
    steady = scoring.performance_profile([[0.95, 0.95], [0.3, 0.3]], (0.5,))
    assert [float(v[0]) for v in steady] == [0.5, 0.5, 0.5]


def test_profiles_cover_the_domains_with_an_achievable_return_that_someone_learned_on(cross_sim):
    ((kind, chosen),) = aggregates.groups(cross_sim)
    profile = aggregates.profiles(chosen)
    assert profile["domains"] == ["mujoco/double_pendulum", "pybullet/double_pendulum"]
    assert profile["left_out"] == ["dmc/double_pendulum"]  # no seed of any agent balances it
    assert list(profile["agents"]) == ["clac", "mirl", "sac"]
    estimate, low, high = profile["agents"]["clac"]["extreme"]
    k = aggregates.TAUS.index(0.75)
    by_hand = np.mean(
        [
            np.mean(
                [
                    v / analysis.ACHIEVABLE[d] > 0.75
                    for v in schema.ranked(chosen[d]["clac"][1])[0][d]["extreme"].values()
                ]
            )
            for d in profile["domains"]
        ]
    )
    assert estimate[k] == pytest.approx(by_hand) and low[k] <= estimate[k] <= high[k]
    assert list(estimate) == sorted(estimate, reverse=True)  # a profile never rises with the threshold
    lines = aggregates.markdown(aggregates.section(kind, chosen), tables.md)
    assert any(line.startswith("Performance profiles: the fraction of an agent's seeds") for line in lines)
    row = next(line for line in lines if line.startswith("| clac | extreme |"))
    assert f"{estimate[k]:.2f} [{low[k]:.2f}, {high[k]:.2f}]" in row
    # no profile from one domain with a scale (the quick board's N-chain has none)
    one = {n: e for n, e in cross_sim.items() if "dmc" not in n and "mujoco" not in n}
    assert (
        aggregates.groups(one) == []
        and aggregates.profiles({d: chosen[d] for d in ["pybullet/double_pendulum"]}) is None
    )
