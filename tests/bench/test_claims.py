"""The paper's three claims on synthetic per-seed data whose verdicts are known."""

import numpy as np
import pytest

from bench.results import claims, scoring

SEEDS = 8
STEPS, BLOCKS = 1000, 2  # the N-chain's final block is steps 500-1000


def keyed_by_mode(deterministic, stochastic=()):
    """Episodes as a run's store gives them (``report.load``): keyed by evaluation mode."""
    return {"deterministic": list(deterministic), "stochastic": list(stochastic)}


def chain_episodes(agent, seed, good):
    """Training episodes of the final block: perfect play (5 steps, -4) or none (100 steps at -1)."""
    length, ret = (5, -4.0) if good else (100, -100.0)
    return [
        {"domain": "nchain", "agent": agent, "seed": seed, "timestep": t, "return": ret, "length": length}
        for t in range(500 + length, STEPS + 1, length)
    ]


def robot(agent, seed, train, split, area):
    episodes = [
        {"domain": "pybullet/double_pendulum", "agent": agent, "seed": seed, "split": s, "idx": 0, "return": v}
        for s, v in (("train", train), ("random", split), ("extreme", split))
    ]
    curve = [
        {
            "domain": "pybullet/double_pendulum",
            "agent": agent,
            "seed": seed,
            "timestep": t,
            "return": area,
            "length": 50,
        }
        for t in range(50, STEPS + 1, 50)
    ]
    return episodes, curve


def run(nchain_good, robot_numbers):
    """``nchain_good[agent](seed)``: perfect play in the final block or not;
    ``robot_numbers[agent](seed)``: (train return, split return, training-curve level)."""
    episodes, curves = [], []
    for agent in ("clac", "sac", "mirl"):
        for seed in range(SEEDS):
            curves += chain_episodes(agent, seed, nchain_good[agent](seed))
            e, c = robot(agent, seed, *robot_numbers[agent](seed))
            episodes += e
            curves += c
    plans = {"nchain": {"steps": STEPS, "blocks": BLOCKS}, "pybullet/double_pendulum": {"steps": STEPS, "blocks": 1}}
    found = claims.claims(
        {"info": {"resolved": {"domains": plans}}, "episodes": keyed_by_mode(episodes), "curves": curves}
    )
    return {c["claim"]: c for c in found}


def test_supported():
    found = run(
        {"clac": lambda s: True, "sac": lambda s: False, "mirl": lambda s: False},
        {
            "clac": lambda s: (100.0, 99.0 - s % 2, 100.0 + s % 3),  # keeps its training return
            "sac": lambda s: (100.0, 50.0 + s % 2, 99.0 + s % 3),  # loses half of it
            "mirl": lambda s: (90.0, 40.0, 80.0),
        },
    )
    assert {k: c["verdict"] for k, c in found.items()} == {1: "supported", 2: "supported", 3: "supported"}
    steps = next(c for c in found[1]["comparisons"] if c["quantity"].startswith("steps") and c["versus"] == "sac")
    assert steps["estimate"] == pytest.approx(500 - 25)  # SAC never recovers (500); CLAC within the first window (25)
    kept = next(c for c in found[2]["comparisons"] if c["quantity"].startswith("extreme / train of CLAC itself"))
    assert kept["verdict"] == "supported" and kept["estimate"] == pytest.approx(
        np.mean([(99 - s % 2) / 100 for s in range(8)])
    )


def test_contradicted():
    found = run(
        {"clac": lambda s: False, "sac": lambda s: True, "mirl": lambda s: True},
        {
            "clac": lambda s: (100.0, 40.0 + s % 2, 50.0 + s % 3),  # loses more, learns half as well
            "sac": lambda s: (100.0, 95.0, 100.0),
            "mirl": lambda s: (100.0, 95.0, 100.0),
        },
    )
    assert {k: c["verdict"] for k, c in found.items()} == {1: "contradicted", 2: "contradicted", 3: "contradicted"}


def test_inconclusive():
    found = run(
        # half the CLAC seeds recover, half the SAC and MIRL seeds do, paired against each other
        {"clac": lambda s: s % 2 == 0, "sac": lambda s: s % 2 == 1, "mirl": lambda s: s % 2 == 1},
        {
            "clac": lambda s: (100.0, 90.0 + (10.0 if s % 2 else -10.0), 120.0 if s % 2 else 100.0),
            "sac": lambda s: (100.0, 90.0, 100.0),
            "mirl": lambda s: (100.0, 90.0, 100.0),
        },
    )
    assert {k: c["verdict"] for k, c in found.items()} == {1: "inconclusive", 2: "inconclusive", 3: "inconclusive"}
    ratio = found[3]["comparisons"][0]
    assert ratio["ci_low"] < 1.1 < ratio["ci_high"]  # straddles the edge of "similar"


def test_a_claim_without_the_agents_it_compares_is_inconclusive():
    found = run(
        {"clac": lambda s: True, "sac": lambda s: True, "mirl": lambda s: True},
        {a: (lambda s: (100.0, 90.0, 100.0)) for a in ("clac", "sac", "mirl")},
    )
    only_clac = claims.robot_claim({"clac": {"train": {0: 1.0}, "random": {0: 1.0}}}, "pybullet/ant")
    assert all(c["n_seeds"] == 0 for c in only_clac["comparisons"] if c["versus"] != "clac")  # no SAC, no MIRL
    assert claims.overall([c["verdict"] for c in only_clac["comparisons"] if c["verdict"]]) == "inconclusive"
    assert found[2]["verdict"] == "inconclusive"  # identical agents: every difference is exactly 0


def test_the_report_section_names_each_claim_and_verdict():
    found = run(
        {"clac": lambda s: True, "sac": lambda s: False, "mirl": lambda s: False},
        {a: (lambda s: (100.0, 90.0, 100.0)) for a in ("clac", "sac", "mirl")},
    )
    text = "\n".join(claims.markdown(sorted(found.values(), key=lambda c: c["claim"])))
    assert "**Claim 1, nchain (training curves): supported.**" in text
    assert "**Claim 2, pybullet/double_pendulum (deterministic evaluation): inconclusive.**" in text
    assert "| steps_to_within_5pct (other - CLAC) | sac | 475 [475, 475] | 8 | supported |" in text


def test_claim_2_is_judged_in_each_evaluation_mode_and_says_which():
    """A run with stochastic evaluation gets claim 2 twice: CLAC keeps its return when sampling, not when greedy."""
    episodes, stochastic, curves = [], [], []
    for agent in ("clac", "sac", "mirl"):
        for seed in range(SEEDS):
            greedy, _ = robot(agent, seed, 100.0, 50.0 + seed % 2, 100.0)  # everyone loses half
            sampled, c = robot(agent, seed, 100.0, (99.0 if agent == "clac" else 50.0) + seed % 2, 100.0)
            episodes += greedy
            stochastic += sampled
            curves += c
    plans = {"pybullet/double_pendulum": {"steps": STEPS, "blocks": 1}}
    data = {"info": {"resolved": {"domains": plans}}, "episodes": keyed_by_mode(episodes, stochastic)}
    found = claims.claims({**data, "curves": curves})
    by_mode = {c["mode"]: c["verdict"] for c in found if c["claim"] == 2}
    assert by_mode == {"deterministic": "contradicted", "stochastic": "supported"}  # greedy CLAC keeps half: not kept
    assert {c["mode"] for c in found if c["claim"] == 3} == {"training"}


def test_clacs_own_retention_is_judged_against_its_band():
    """Claim 2 judged whole: "CLAC keeps its training performance" is decided, not only printed. Losing 5%
    keeps it, losing 30% does not, even when the others lose more still."""

    def claim2(clac_split):
        return run(
            {a: (lambda s: True) for a in ("clac", "sac", "mirl")},
            {
                "clac": lambda s: (100.0, clac_split + s % 2, 100.0),
                "sac": lambda s: (100.0, 20.0 + s % 2, 100.0),
                "mirl": lambda s: (100.0, 20.0 + s % 2, 100.0),
            },
        )[2]

    def kept(claim):
        return {
            c["quantity"].split(" ")[0]: c["verdict"] for c in claim["comparisons"] if "CLAC itself" in c["quantity"]
        }

    assert (
        kept(claim2(95.0)) == {"random": "supported", "extreme": "supported"} and claim2(95.0)["verdict"] == "supported"
    )
    lost = claim2(70.0)
    assert kept(lost) == {"random": "contradicted", "extreme": "contradicted"}
    assert lost["verdict"] == "contradicted"  # the gaps alone (others lose more) would have supported it


def test_claim_3_says_how_many_seeds_would_decide_it():
    assert claims.seeds_for_band(1.0, 0.85, 1.15, 20) == (
        "about 45 seeds would fit the interval inside [0.9, 1.1] at this spread and estimate (now 20; half-width 0.15, "
        "room 0.1)"
    )
    assert claims.seeds_for_band(1.0, 0.95, 1.05, 20).startswith("20 seeds suffice")
    assert "not reachable by more seeds" in claims.seeds_for_band(1.2, 1.1, 1.3, 20)
    found = run(
        {a: (lambda s: True) for a in ("clac", "sac", "mirl")},
        {a: (lambda s: (100.0, 90.0, 100.0 + 10 * (s % 3))) for a in ("clac", "sac", "mirl")},
    )
    (note,) = found[3]["notes"]
    assert note.startswith("Seeds for a decision: ")
    assert note in "\n".join(claims.markdown([found[3]]))


def engine_claim(engine: str, numbers: dict) -> dict:
    """Claim 2 (deterministic) on ``engine``'s pendulum from each agent's ``numbers(seed)`` (see :func:`robot`)."""
    episodes = []
    for agent, per_seed in numbers.items():
        for seed in range(SEEDS):
            e, _ = robot(agent, seed, *per_seed(seed))
            episodes += [{**x, "domain": f"{engine}/double_pendulum"} for x in e]
    scores = claims.scoring.seed_scores(episodes)[f"{engine}/double_pendulum"]
    claim = {**claims.robot_claim(scores, f"{engine}/double_pendulum"), "mode": "deterministic"}
    claim["verdict"] = claims.overall([c["verdict"] for c in claim["comparisons"] if c["verdict"]])
    return claim


def test_claims_on_several_engines_are_put_side_by_side():
    pendulum = {"clac": lambda s: (100.0, 99.0 - s % 2, 100.0), "sac": lambda s: (100.0, 50.0 + s % 2, 100.0)}
    found = [
        engine_claim("pybullet", pendulum),
        engine_claim("mujoco", {"clac": pendulum["sac"], "sac": pendulum["clac"]}),
    ]
    (group,) = claims.across_engines(found)
    assert group["engines"] == ["mujoco", "pybullet"] and group["task"] == "double_pendulum"
    assert group["verdicts"] == {"mujoco": "contradicted", "pybullet": "inconclusive"}  # MIRL missing: not supported
    # labels side by side, never "the engines disagree": that would take a test of the difference
    assert group["summary"] == (
        "each engine's verdict: mujoco contradicted, pybullet inconclusive "
        "(labels side by side, not a test of a difference between engines)"
    )
    text = "\n".join(claims.markdown(found))
    assert "**Claim 2, double_pendulum (deterministic evaluation) across engines:** each engine's verdict" in text
    assert "agree" not in text
    assert "| quantity | versus | mujoco | pybullet |" in text
    side_by_side = text.split("### The claims across engines")[1].splitlines()
    row = next(line for line in side_by_side if line.startswith("| extreme gap (other - CLAC) | sac |"))
    assert "contradicted" in row and "supported" in row  # each engine's own verdict in its column


def test_engines_judged_over_different_comparisons_say_which_one_lacks():
    """A cross-sim board part way: MIRL's entry is in on PyBullet, not yet on MuJoCo. The engines' verdicts are
    then reached over different comparisons, and the summary names what the lacking engine was judged without."""
    pendulum = {a: (lambda s: (100.0, 99.0 - s % 2, 100.0)) for a in ("clac", "sac", "mirl")}
    found = [engine_claim("pybullet", pendulum), engine_claim("mujoco", {a: pendulum[a] for a in ("clac", "sac")})]
    (group,) = claims.across_engines(found)
    assert group["summary"].endswith(" (judged without mirl on mujoco)"), group["summary"]
    text = "\n".join(claims.markdown(found))
    side_by_side = text.split("### The claims across engines")[1].splitlines()
    row = next(line for line in side_by_side if line.startswith("| extreme gap (other - CLAC) | mirl |"))
    assert row.split(" | ")[2] == "n/a (no seeds)"  # the mujoco column
    same = claims.across_engines([found[0], {**found[0], "domain": "mujoco/double_pendulum"}])  # all three on both
    assert "judged without" not in same[0]["summary"]


DOMAIN = "pybullet/double_pendulum"


def pendulum_draws(returns):
    """Episodes of 8 seeds on 40 shared draws per split: ``returns(agent, seed, split, idx)``."""
    return [
        {"domain": DOMAIN, "agent": a, "seed": s, "split": sp, "idx": i, "return": returns(a, s, sp, i)}
        for a in ("clac", "sac", "mirl")
        for s in range(SEEDS)
        for sp in ("train", "random", "extreme")
        for i in range(40)
    ]


def claim_2(episodes):
    plans = {"pybullet/double_pendulum": {"steps": STEPS, "blocks": 1}}
    found = claims.claims({"info": {"resolved": {"domains": plans}}, "episodes": keyed_by_mode(episodes), "curves": []})
    return next(c for c in found if c["claim"] == 2)


def test_with_draw_free_returns_the_two_way_interval_is_the_seed_interval():
    """When no return depends on its draw, resampling the draws changes nothing: the interval over seeds
    and draws is exactly the one over seeds (the same seed resamples)."""

    def returns(agent, seed, split, idx):
        return 100.0 - (seed * 3.0 if agent == "sac" and split == "extreme" else 0.0) - (split != "train") * seed

    rows = pendulum_draws(returns)
    two_way = claim_2(rows)["comparisons"]
    seeds_only = claims.robot_claim(scoring.seed_scores(rows)[DOMAIN], DOMAIN)
    for mine, theirs in zip(two_way, seeds_only["comparisons"], strict=True):
        assert mine["interval"] == "seeds and draws" and theirs["interval"] == "seeds"
        assert (mine["estimate"], mine["ci_low"], mine["ci_high"]) == pytest.approx(
            (theirs["estimate"], theirs["ci_low"], theirs["ci_high"])
        )
    sac = next(c for c in two_way if c["quantity"] == "extreme gap (other - CLAC)" and c["versus"] == "sac")
    assert sac["estimate"] == pytest.approx(3.0 * np.mean(range(SEEDS)))  # SAC loses 3 s more on seed s


def test_draws_that_are_hard_for_every_seed_are_not_taken_for_a_difference_between_agents():
    """SAC drops the pendulum on a quarter of the extreme draws, on every seed alike, and otherwise matches
    CLAC. Over seeds alone the gap looks exact (every seed loses the same); the draws decide how many hard
    ones there are, and resampling them says so. The estimate is the same either way."""
    hard = np.random.default_rng(3).random(40) < 0.25

    def returns(agent, seed, split, idx):
        return 1000.0 if (agent == "sac" and split == "extreme" and hard[idx]) else 9000.0

    rows = pendulum_draws(returns)
    sac = next(
        c
        for c in claim_2(rows)["comparisons"]
        if c["quantity"] == "extreme gap (other - CLAC)" and c["versus"] == "sac"
    )
    assert sac["estimate"] == pytest.approx(8000.0 * hard.mean())  # every seed's gap: 8,000 x the hard share
    assert sac["interval"] == "seeds and draws"
    assert sac["ci_low"] < sac["estimate"] < sac["ci_high"] and sac["ci_high"] - sac["ci_low"] > 1000.0
    seeds_only = claims.robot_claim(scoring.seed_scores(rows)[DOMAIN], DOMAIN)
    old = next(c for c in seeds_only["comparisons"] if c["quantity"].startswith("extreme gap") and c["versus"] == "sac")
    assert old["ci_low"] == pytest.approx(old["ci_high"])  # what the seeds alone would have claimed: certainty


def test_a_missing_episode_drops_its_draw_and_a_lone_seed_keeps_the_interval_over_seeds():
    rows = pendulum_draws(lambda a, s, sp, i: 100.0 + s)
    # clac's seed 0 has no episode on train draw 0 (a failed episode is not stored): that draw is left out
    lost = claim_2([r for r in rows if not (r["agent"] == "clac" and r["seed"] == 0 and r["idx"] == 0)])
    assert {c["interval"] for c in lost["comparisons"]} == {"seeds and draws"}
    assert claims._returned([1.0, None, 3.0]) == {0: 1.0, 2: 3.0}  # an entry's failed episode: likewise
    lone = {("clac", "train"): {0: {0: 1.0}}, ("clac", "extreme"): {0: {0: 1.0}}}
    assert claims.two_way_interval(lone, len) is None  # one seed: nothing to resample
    cells = {("clac", "train"): {0: {0: 1.0}, 1: {0: None}}, ("clac", "extreme"): {0: {0: 1.0}, 1: {0: 2.0}}}
    assert claims.two_way_interval(cells, len) is None  # a failed episode in a shared draw: no two-way interval


def test_claims_from_entries_resample_the_draws_the_entries_carry():
    hard = np.random.default_rng(3).random(40) < 0.25
    rows = pendulum_draws(lambda a, s, sp, i: 1000.0 if (a == "sac" and sp == "extreme" and hard[i]) else 9000.0)
    per_seed, episodes = {}, {}
    for r in rows:  # as entries hold them: seeds as text, each seed's returns in draw order
        by_seed = episodes.setdefault(r["agent"], {}).setdefault(DOMAIN, {}).setdefault(r["split"], {})
        by_seed.setdefault(str(r["seed"]), []).append(r["return"])
    for agent, domains in episodes.items():
        per_seed[agent] = {
            DOMAIN: {sp: {s: float(np.mean(v)) for s, v in seeds.items()} for sp, seeds in domains[DOMAIN].items()}
        }

    def sac_gap(found):
        claim = next(c for c in found if c["claim"] == 2)
        return next(
            c for c in claim["comparisons"] if c["quantity"] == "extreme gap (other - CLAC)" and c["versus"] == "sac"
        )

    found = claims.from_entries({"deterministic": per_seed}, {}, [DOMAIN], {"deterministic": episodes})
    bare = claims.from_entries({"deterministic": per_seed}, {}, [DOMAIN])  # schema-1 entries carry no episodes
    with_draws, without = sac_gap(found), sac_gap(bare)
    assert "] † |" in "\n".join(claims.markdown(bare)) and "] † |" not in "\n".join(claims.markdown(found))
    from_run = sac_gap(
        claims.claims(
            {
                "info": {"resolved": {"domains": {DOMAIN: {"steps": STEPS}}}},
                "episodes": keyed_by_mode(rows),
                "curves": [],
            }
        )
    )
    assert with_draws == from_run and with_draws["interval"] == "seeds and draws"
    assert without["interval"] == "seeds" and without["estimate"] == pytest.approx(with_draws["estimate"])


def flat(level, others_split, seeds=SEEDS):
    """Per-seed scores: CLAC at ``level`` on every split (it loses nothing), SAC and MIRL at ``level`` in
    training and ``others_split`` on the other splits."""
    return {
        a: {
            sp: {s: (others_split if (a != "clac" and sp != "train") else level) + s % 2 for s in range(seeds)}
            for sp in ("train", "random", "extreme")
        }
        for a in ("clac", "sac", "mirl")
    }


FLOOR = {"zero": 320.0, "random": 245.0}  # the dm_control pendulum's, roughly: doing nothing beats random actions


def test_an_agent_that_learned_nothing_is_not_read_as_robust():
    """CLAC below the floor on every split keeps all of its (nothing): without the floor that reads as claim 2
    supported; with it, every comparison leaning on CLAC is not judged and says why, and so is the claim."""
    blind = claims.robot_claim(flat(300.0, 200.0), DOMAIN)
    assert {c["verdict"] for c in blind["comparisons"]} == {"supported"}  # what a reader would have been told
    found = claims.robot_claim(flat(300.0, 200.0), DOMAIN, floor=FLOOR)
    assert {c["verdict"] for c in found["comparisons"]} == {claims.NOT_JUDGED}
    assert all(c["reason"].startswith("clac") for c in found["comparisons"])
    assert claims.claim_verdict(found["comparisons"]) == claims.NOT_JUDGED
    assert found["learning"]["agents"]["clac"]["learned"] is False
    note = found["notes"][0]
    assert "doing nothing (320) and uniform random actions (245)" in note
    assert "clac 300.5 [300.1, 300.9] (did not learn)" in note and "6 comparisons leaning on clac, mirl and sac" in note
    # trained agents at the same shape are judged as before
    learned = claims.robot_claim(flat(9000.0, 5000.0), DOMAIN, floor=FLOOR)
    assert {c["verdict"] for c in learned["comparisons"]} == {"supported"}
    assert "not judged" not in learned["notes"][0] and "(did not learn)" not in learned["notes"][0]


def test_only_the_comparisons_leaning_on_the_untrained_agent_go_unjudged():
    scores = flat(9000.0, 5000.0)
    scores["mirl"] = {sp: {s: 300.0 for s in range(SEEDS)} for sp in ("train", "random", "extreme")}
    found = claims.robot_claim(scores, DOMAIN, floor=FLOOR)
    verdicts = {(c["quantity"].split(" ")[0], c["versus"]): c["verdict"] for c in found["comparisons"]}
    assert verdicts == {
        ("random", "sac"): "supported",
        ("random", "mirl"): claims.NOT_JUDGED,
        ("random", "clac"): "supported",
        ("extreme", "sac"): "supported",
        ("extreme", "mirl"): claims.NOT_JUDGED,
        ("extreme", "clac"): "supported",
    }
    assert claims.claim_verdict(found["comparisons"]) == "supported"  # judged on what can be judged
    # claim 3: one agent learning and the other not is a real difference; both at the floor is not similarity
    learning, floor = found["learning"]["agents"], found["learning"]["floor"]
    area = {a: {s: 100.0 + s for s in range(SEEDS)} for a in ("clac", "sac")}
    assert claims.training_verdict(area, DOMAIN, (learning, floor))["comparisons"][0]["verdict"] == "supported"
    neither = {**learning, "clac": {**learning["clac"], "learned": False}, "sac": {**learning["sac"], "learned": False}}
    alike = claims.training_verdict(area, DOMAIN, (neither, floor))
    assert alike["comparisons"][0]["verdict"] == claims.NOT_JUDGED
    one = claims.training_verdict(area, DOMAIN, ({**learning, "sac": neither["sac"]}, floor))
    assert one["comparisons"][0]["verdict"] == "supported"


def test_the_floor_is_what_doing_nothing_scores_on_the_train_split():
    """The trivial policies play the train split's first draws with the agents' own episode seeds: on the
    dm_control pendulum, zero force scores 278-364 per start (docs/domains.md) and beats random actions; on
    MuJoCo's the pendulum falls within a few dozen steps. From a resolved suite the claims compute it."""
    from bench.plan.suite import load_suite, resolve
    from bench.results import reference

    protocol = resolve(load_suite("cross-sim")).resolved
    dmc = reference.trivial_returns(protocol, "dmc/double_pendulum")
    assert 278 < dmc["zero"] < 364 and dmc["random"] < dmc["zero"]
    mujoco = reference.trivial_returns(protocol, "mujoco/double_pendulum")
    assert 0 < mujoco["random"] < mujoco["zero"] < 9.36 * 50  # under 50 balanced steps' worth
    per_seed = {"deterministic": {a: {"dmc/double_pendulum": flat(300.0, 200.0)[a]} for a in ("clac", "sac", "mirl")}}
    found = claims.from_entries(per_seed, {}, ["dmc/double_pendulum"], protocol=protocol)
    claim2 = next(c for c in found if c["claim"] == 2)
    assert claim2["learning"]["floor"] == dmc and claim2["verdict"] == "not judged"
    unjudged = claims.from_entries(per_seed, {}, ["dmc/double_pendulum"])[0]  # no protocol: no floor, but
    assert "learning" not in unjudged and unjudged["verdict"] == "not judged"  # dm_control is never judged
    assert "no agent balances" in unjudged["comparisons"][0]["reason"]
    mujoco_seeds = {
        "deterministic": {a: {"mujoco/double_pendulum": flat(300.0, 200.0)[a]} for a in ("clac", "sac", "mirl")}
    }
    assert claims.from_entries(mujoco_seeds, {}, ["mujoco/double_pendulum"])[0]["verdict"] == "supported"
