"""Aggregates across a board's domains: rliable's probability of improvement, and who takes part in it."""

from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from bench.boards import aggregates, schema, tables
from bench.results import scoring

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
