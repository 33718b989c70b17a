"""The analysis plan's rules (docs/analysis-plan.md), on made data whose answer is known and on the committed boards."""

from pathlib import Path

import numpy as np
import pytest

from bench.boards import extensions, schema
from bench.results import analysis

BOARDS = Path(__file__).resolve().parents[2] / "leaderboards"


def _episodes(gap_sac: float, gap_clac: float, seeds: int = 20, draws: int = 40, level: float = 9000.0, noise=50.0):
    """Paired episodes: every agent's train draw i and split draw i differ by its gap plus per-(seed, draw) noise."""
    rng = np.random.default_rng(1)
    out = {}
    for agent, gap in (("sac", gap_sac), ("clac", gap_clac), ("mirl", gap_clac)):
        modes = {}
        for mode in analysis.MODES:
            start = {s: {i: level + rng.normal(0, 300) for i in range(draws)} for s in range(seeds)}
            splits = {"train": start}
            for split in analysis.SPLITS:
                splits[split] = {
                    s: {i: start[s][i] - gap + rng.normal(0, noise) for i in range(draws)} for s in range(seeds)
                }
            modes[mode] = splits
        out[agent] = modes
    return out


def test_a_clear_effect_is_supported_and_its_opposite_contradicted():
    supported = analysis.claim2(_episodes(gap_sac=400, gap_clac=100), "mujoco/double_pendulum")
    assert supported["verdict"] == analysis.SUPPORTED
    primary = next(r for r in supported["comparisons"] if r["primary"])
    assert (primary["versus"], primary["split"], primary["mode"]) == ("sac", "extreme", "deterministic")
    assert primary["bca"][0] > 0 and primary["estimate"] == pytest.approx(300, abs=30)
    against = analysis.claim2(_episodes(gap_sac=100, gap_clac=400), "mujoco/double_pendulum")
    assert against["verdict"] == analysis.CONTRADICTED
    # the reason names the primary as well as the Holm-significant secondary ones (MIRL's gaps here are CLAC's)
    assert against["why"].startswith("the primary comparison lies below 0; Holm-significant against: sac random")
    assert "mirl" not in against["why"]
    null = analysis.claim2(_episodes(gap_sac=100, gap_clac=100), "mujoco/double_pendulum")
    assert null["verdict"] == analysis.INCONCLUSIVE


def test_paired_draws_cancel_the_start_states_luck():
    """Start states vary by 300 between draws; the physics' effect is the same on all: the interval is narrow."""
    found = analysis.claim2(_episodes(gap_sac=150, gap_clac=100, noise=20), "mujoco/double_pendulum")
    primary = next(r for r in found["comparisons"] if r["primary"])
    assert primary["bca"][1] - primary["bca"][0] < 40


def test_competence_and_dm_control_are_not_judged():
    low = analysis.claim2(_episodes(400, 100, level=1000.0), "mujoco/double_pendulum")
    assert low["verdict"] == analysis.NOT_JUDGED and "competent" in low["why"]
    assert low["competence"]["clac"]["failure_rate"] == 1.0
    dmc = analysis.claim2(_episodes(4, 1, level=900.0), "dmc/double_pendulum")
    assert dmc["verdict"] == analysis.NOT_JUDGED and "dm_control" in dmc["why"]


def test_holm_and_the_monte_carlo_margin():
    assert analysis.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    row = {"bca": [0.5, 10.0], "mc_se": [0.2, 0.2]}  # the lower bound within 3 MC errors of 0
    assert analysis.verdict(row) == analysis.AT_MARGIN
    assert analysis.verdict({"bca": [0.7, 10.0], "mc_se": [0.2, 0.2]}) == analysis.SUPPORTED


def test_bca_agrees_with_the_t_interval_on_normal_data():
    x = np.random.default_rng(0).normal(5.0, 2.0, size=200)
    (low, high), (t_low, t_high, _) = analysis.bca(x), analysis.t_check(x)
    assert low == pytest.approx(t_low, abs=0.05) and high == pytest.approx(t_high, abs=0.05)


@pytest.fixture(scope="module")
def cross_sim():
    chosen = {}
    for agent in ("clac", "sac", "mirl"):
        for engine in ("pybullet", "mujoco", "dmc"):
            entry = schema.Entry.model_validate_json((BOARDS / "cross-sim" / f"{agent}-{engine}-fp32.json").read_text())
            chosen.setdefault(next(iter(entry.protocol["domains"])), {})[agent] = entry
    return chosen


def decided(label: str) -> str:
    """What a label decides: inconclusive at the Monte-Carlo margin decides nothing, as inconclusive."""
    return analysis.INCONCLUSIVE if label == analysis.AT_MARGIN else label


def holds_over_bootstrap_seeds(by_domain, found) -> None:
    """Each comparison's BCa bounds drawn again with 19 more bootstrap seeds give its label again (the Monte-Carlo
    margin keeps a bound near 0 from deciding), and so do claim 3's, for ``found`` from ``by_domain``'s entries."""
    for claim in found["claim2"]:
        episodes = analysis.episodes_of(by_domain[claim["domain"]], claim["domain"])
        for row in claim["comparisons"]:
            seeds = sorted(
                set(episodes[row["versus"]][row["mode"]]["train"]) & set(episodes["clac"][row["mode"]]["train"])
            )
            per_seed = analysis.contrast(episodes, row["versus"], row["split"], row["mode"], seeds).mean(axis=1)
            first = decided(analysis.verdict(row))
            for seed in range(1, 20):
                again = {**row, "bca": list(analysis.bca(per_seed, seed=seed))}
                assert decided(analysis.verdict(again)) == first, (claim["domain"], row["versus"], row["split"], seed)
    for claim in found["claim3"]:
        entries = by_domain[claim["domain"]]
        area = {
            a: {int(k): v for k, v in entries[a].training[claim["domain"]]["training_area"].items()} for a in entries
        }
        for seed in range(1, 20):
            assert analysis.claim3(area, claim["domain"], seed)["verdict"] == claim["verdict"] or claim["verdict"] == (
                analysis.NOT_JUDGED
            )


def labels(found):
    """The whole pipeline's labels in ``found`` (Holm, competence, each claim's verdict and its reason)."""
    claim2 = {
        (c["domain"], r["versus"], r["split"], r["mode"]): decided(r.get("verdict", "-"))
        for c in found["claim2"]
        for r in c["comparisons"]
    }
    return (
        {c["domain"]: (c["verdict"], c["why"]) for c in found["claim2"]},
        claim2,
        {c["domain"]: c["verdict"] for c in found["claim3"]},
    )


def test_no_committed_verdict_turns_over_20_bootstrap_seeds(cross_sim):
    """The plan's section 4, on the committed protocol-1 entries."""
    holds_over_bootstrap_seeds(cross_sim, analysis.from_entries(cross_sim))


def test_the_committed_boards_claims_do_not_rest_on_the_bootstrap_seed(cross_sim):
    """The whole pipeline (Holm, competence, the claim's label) with another bootstrap seed: the same claims."""
    first = labels(analysis.from_entries(cross_sim))
    assert first[0]["dmc/double_pendulum"][0] == analysis.NOT_JUDGED
    for seed in (1,):
        assert labels(analysis.from_entries(cross_sim, seed=seed)) == first


def test_the_60_seed_mujoco_verdict_does_not_rest_on_the_bootstrap_seed():
    """The plan's verdict at 60 seeds on MuJoCo (each 20-seed protocol-2 entry pooled with its extension, as the
    board does): contradicted, with the primary wholly below 0; every comparison's label holds over 20 bootstrap
    seeds, and the whole claim over another."""
    entries = {}
    for agent in ("clac", "sac", "mirl"):
        for name in (f"{agent}-mujoco-fp32-paired", f"{agent}-mujoco-fp32-paired-s20-59"):
            entries[name] = schema.Entry.model_validate_json((BOARDS / "cross-sim" / f"{name}.json").read_text())
    domain = "mujoco/double_pendulum"
    by_domain = {domain: {e.agent.name: e for e in extensions.pooled(entries).values()}}
    found = analysis.from_entries(by_domain)
    (claim,) = found["claim2"]
    assert claim["verdict"] == analysis.CONTRADICTED and claim["why"].startswith("the primary comparison lies below 0")
    primary = next(r for r in claim["comparisons"] if r["primary"])
    assert primary["n_seeds"] == 60 and primary["bca"][1] < 0
    holds_over_bootstrap_seeds(by_domain, found)
    assert labels(analysis.from_entries(by_domain, seed=1)) == labels(found)


def test_the_page_says_how_many_seeds_would_decide_only_an_undecided_primary():
    def text(gap_sac, gap_clac, domain="mujoco/double_pendulum", noise=50.0):
        found = {"claim2": [analysis.claim2(_episodes(gap_sac, gap_clac, noise=noise), domain)], "claim3": []}
        return "\n".join(analysis.markdown(found))

    assert "Seeds for a decision" not in text(400, 100)  # decided: supported
    undecided = text(105, 100, noise=2000.0)
    assert "**Claim 2, mujoco/double_pendulum: inconclusive**" in undecided
    assert "Seeds for a decision: the primary's t interval would clear 0 at about" in undecided
    assert "Seeds for a decision" not in text(105, 100, "dmc/double_pendulum", noise=2000.0)  # not judged
