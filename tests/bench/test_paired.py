"""Protocol version 2: paired draws share their start states across splits, and draws evaluated in lockstep
chunks re-run to the same returns, whatever sample of them is re-run."""

import dataclasses

import numpy as np
import pytest

import algos
import domains
from algos.policy import PolicyStack, export
from bench.plan.suite import load_suite, resolve
from bench.worker import evaluation, jobs


def _job(suite: str, domain_id: str) -> jobs.Job:
    return resolve(load_suite(suite), scale=0.001, seeds=1, agents=["sac"], domain_ids=[domain_id]).jobs[0]


def _first_observations(job: jobs.Job, idx: int) -> dict[str, tuple[np.ndarray, dict]]:
    env = domains.make(job.domain, seed=0)
    try:
        out = {}
        for split in ("train", "random", "extreme"):
            draw = domains.eval_manifest(job.domain, job.split_of(split), job.eval_episodes, seed=job.eval_seed)[idx]
            reset_seed, _ = evaluation.draw_seeds(job, split, idx)
            obs, info = env.reset(seed=reset_seed, options={"params": draw})
            out[split] = (np.array(obs, copy=True), info["params"])
        return out
    finally:
        env.close()


@pytest.mark.parametrize("domain_id", ["pybullet/double_pendulum", "mujoco/double_pendulum", "dmc/double_pendulum"])
def test_paired_draws_start_every_split_from_train_draw_i(domain_id):
    paired, own = _job("cross-sim", domain_id), _job("cross-sim@1", domain_id)
    assert (paired.eval_pairing, own.eval_pairing) == ("start", "split")
    assert paired.eval_episodes == 500
    for idx in (0, 3, 49):
        firsts = _first_observations(paired, idx)
        train_obs, train_params = firsts["train"]
        for split in ("random", "extreme"):
            obs, params = firsts[split]
            np.testing.assert_array_equal(obs, train_obs, err_msg=f"{split} draw {idx} starts elsewhere")
            assert params != train_params  # the same start, other physics
        # protocol 1: each split's draws from their own reset seeds (so the test above can fail)
        unpaired = _first_observations(own, idx)
        assert not np.array_equal(unpaired["extreme"][0], unpaired["train"][0])
    for split in ("random", "extreme"):  # and the stochastic mode's noise stream is train draw i's too
        assert evaluation.draw_seeds(paired, split, 7)[1] == evaluation.draw_seeds(paired, "train", 7)[1]
        assert evaluation.draw_seeds(own, split, 7)[1] != evaluation.draw_seeds(own, "train", 7)[1]


def test_the_paper_suites_current_version_is_paired_and_version_1_is_as_it_was():
    current, first = resolve(load_suite("paper")).resolved, resolve(load_suite("paper@1")).resolved
    assert (current["eval_pairing"], current["eval_batch"]) == ("start", 5)
    assert current["domains"]["pybullet/double_pendulum"]["eval_episodes"] == 500
    assert "eval_pairing" not in first and "eval_batch" not in first  # version 1's identity holds no new key
    assert first["domains"]["pybullet/double_pendulum"]["eval_episodes"] == 50
    with pytest.raises(ValueError, match="no protocol version 3; it has 1, 2"):
        load_suite("paper@3")


@pytest.fixture(scope="module")
def stack_and_jobs():
    """Two untrained SAC actors on the MuJoCo pendulum (their episodes are short) and their evaluation jobs."""
    base = _job("cross-sim", "mujoco/double_pendulum")
    members, envs = [], []
    for seed in (0, 1):
        env = domains.make(base.domain, split="train", seed=seed)
        members.append(export(algos.make("sac", env, seed=seed)))
        envs.append(env)
    jobs_ = tuple(
        dataclasses.replace(base, seed=s, job_id=f"p-s{s}", eval_episodes=7, eval_batch=3, splits=("train", "extreme"))
        for s in (0, 1)
    )
    yield PolicyStack(members), jobs_, envs
    for env in envs:
        env.close()


def test_a_rerun_of_a_sample_of_draws_gives_the_episodes_of_the_whole_evaluation(stack_and_jobs):
    stack, jobs_, envs = stack_and_jobs
    whole = evaluation.evaluate_batched(jobs_, envs, stack, [None, None], None)
    assert [len(e) for e in whole] == [2 * 2 * 7] * 2  # modes x splits x draws, for each member
    chosen = {("deterministic", "extreme", 4), ("stochastic", "train", 6), ("stochastic", "extreme", 0)}
    again = evaluation.evaluate_batched(jobs_, envs, stack, [None, None], None, chosen)
    for member, rows in enumerate(again):
        assert {(e["mode"], e["split"], e["idx"]) for e in rows} == chosen
        for e in rows:
            (same,) = [
                w for w in whole[member] if (w["mode"], w["split"], w["idx"]) == (e["mode"], e["split"], e["idx"])
            ]
            assert e["return"] == same["return"] and e["length"] == same["length"]
    # the stochastic mode's episodes differ from the deterministic ones: each has its own noise stream
    det = {(e["split"], e["idx"]): e["return"] for e in whole[0] if e["mode"] == "deterministic"}
    sto = {(e["split"], e["idx"]): e["return"] for e in whole[0] if e["mode"] == "stochastic"}
    assert det != sto


def test_predict_draws_one_draw_wide_is_predict(stack_and_jobs):
    stack = stack_and_jobs[0]
    obs = np.random.default_rng(0).normal(size=(2, 9)).astype(np.float32)
    np.testing.assert_array_equal(stack.predict_draws(obs[:, None, :], True)[:, 0], stack.predict(obs, True))
    import torch as th

    stack.seed_noise([11, 12])
    sampled = stack.predict(obs, False)
    drawn = stack.predict_draws(obs[:, None, :], False, [th.Generator().manual_seed(s) for s in (11, 12)])
    np.testing.assert_array_equal(drawn[:, 0], sampled)


def test_a_traced_protocol_2_episode_is_the_stored_one(tmp_path):
    """`bench trace` re-runs an episode of protocol 2 in its chunk, so the recording shows the episode stored."""
    from bench.worker import policies

    plan = resolve(load_suite("cross-sim"), scale=0.001, seeds=1, agents=["sac"], domain_ids=["mujoco/double_pendulum"])
    protocol = plan.resolved
    protocol["domains"]["mujoco/double_pendulum"]["eval_episodes"] = 7
    (job,) = policies.eval_jobs(protocol, "mujoco/double_pendulum", [0])
    env = domains.make(job.domain, split="train", seed=0)
    policy = export(algos.make("sac", env, seed=0))
    whole = evaluation.evaluate_batched((job,), [env], PolicyStack([policy]), [None], None)[0]
    env.close()
    policies.write(tmp_path, "p-s0", policy)
    # draws 0-2 are a chunk 3 wide, whose forward rounds otherwise than one draw alone: the old re-run missed them
    for mode, split, idx in (
        ("stochastic", "extreme", 1),
        ("deterministic", "random", 2),
        ("deterministic", "train", 6),
    ):
        path, returned, length = policies.trace_one(
            tmp_path, protocol, "p-s0", 0, job.domain, {"mode": mode, "split": split, "idx": idx}
        )
        (stored,) = [e for e in whole if (e["mode"], e["split"], e["idx"]) == (mode, split, idx)]
        assert (returned, length) == (stored["return"], stored["length"])
        assert path.is_file() and path.stat().st_size > 0
