"""A job interrupted after any checkpoint resumes to exactly the results of an uninterrupted one."""

import pytest

from bench.plan.suite import load_suite, resolve
from bench.worker import checkpoints, jobs

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

PLAN = resolve(load_suite("smoke"), seeds=1)


class Killed(Exception):
    pass


@pytest.mark.parametrize("job_id", ["nchain-mirl-s0", "pybullet-double-pendulum-clac-s0"])
def test_resume_from_a_checkpoint_equals_an_uninterrupted_run(job_id, tmp_path, monkeypatch):
    (job,) = [j for j in PLAN.jobs if j.job_id == job_id]
    assert job.chunks == 2
    clean = jobs.run_job(job.to_dict(), str(tmp_path / "clean"))

    save = checkpoints.save

    def save_then_die(*args):
        save(*args)
        raise Killed  # the process dies right after its first checkpoint

    monkeypatch.setattr(checkpoints, "save", save_then_die)
    with pytest.raises(Killed):
        jobs.run_job(job.to_dict(), str(tmp_path / "killed"))
    monkeypatch.setattr(checkpoints, "save", save)
    (tmp_path / "killed" / "checkpoints" / job_id / "chunk-1.tmp").mkdir()  # a half-written checkpoint
    resumed = jobs.run_job(job.to_dict(), str(tmp_path / "killed"))

    assert resumed["steps"] == clean["steps"] == job.steps
    assert resumed["curve"] == clean["curve"]
    assert resumed["episodes"] == clean["episodes"]


def test_nchain_blocks_resample_the_chain_for_every_agent_alike(tmp_path):
    plan = resolve(load_suite("smoke"), seeds=1, domain_ids=["nchain"])
    hidden = {}
    for job in plan.jobs:
        trainer, _, _ = jobs.train(job, tmp_path / job.agent)
        hidden[job.agent] = trainer.models[0].env.envs[0].unwrapped.hidden_values.tolist()
    assert hidden["sac"] == hidden["clac"] == hidden["mirl"]
    import domains

    assert hidden["sac"] != domains.make("nchain", seed=0).unwrapped.hidden_values.tolist()  # block 1 was resampled


def test_block_warmup_restarts_each_block_with_random_steps_and_no_updates(tmp_path):
    """As the authors' scripts call learn() anew per block: learning_starts random steps, no updates, each block."""
    import dataclasses

    (job,) = [j for j in PLAN.jobs if j.job_id == "nchain-mirl-s0"]
    per_block, starts = job.steps // job.blocks, job.agent_kwargs["learning_starts"]
    plain = jobs.train(job, tmp_path / "plain")[0].models[0]
    warm = jobs.train(dataclasses.replace(job, block_warmup=True), tmp_path / "warm")[0].models[0]
    assert plain._n_updates == job.steps - starts
    assert warm._n_updates == job.blocks * (per_block - starts)
    assert warm.learning_starts == starts  # restored after each block, so the checkpoint holds the suite's value
    assert warm.num_timesteps == plain.num_timesteps == job.steps
    assert warm.coefficient.value.item() > plain.coefficient.value.item()  # MIRL's beta did not decay in warm-ups


def test_block_warmup_is_on_in_the_paper_suite_only_for_the_n_chain():
    paper = resolve(load_suite("paper"))
    assert {j.domain: j.block_warmup for j in paper.jobs} == {
        "nchain": True,
        "pybullet/ant": False,
        "pybullet/double_pendulum": False,
    }
    assert "block_warmup" not in resolve(load_suite("quick")).resolved["domains"]["nchain"]  # identity unchanged


def test_stochastic_evaluation_is_reproducible_and_paired_across_agents(tmp_path):
    """Sampled actions with torch seeded from each draw: the same episodes twice, and every agent's noise
    stream starts from the same seed on the same draw."""
    import torch as th

    from bench.worker.evaluation import noise_seed
    from bench.worker.jobs import evaluate, train

    plan = resolve(load_suite("smoke"), domain_ids=["pybullet/double_pendulum"], seeds=1, trainer="sb3")
    job = next(j for j in plan.jobs if j.agent == "clac")
    assert job.eval_modes == ("deterministic", "stochastic")
    trainer, _, _ = train(job, tmp_path)
    (first,) = evaluate(trainer)
    th.manual_seed(12345)  # whatever the global generator held before, the episodes are the same
    (again,) = evaluate(trainer)
    assert first == again
    modes = {e["mode"] for e in first}
    assert modes == {"deterministic", "stochastic"}
    greedy = [e["return"] for e in first if e["mode"] == "deterministic"]
    sampled = [e["return"] for e in first if e["mode"] == "stochastic"]
    assert len(greedy) == len(sampled) == 3 * job.eval_episodes and greedy != sampled
    assert noise_seed(0, "extreme", 1) == noise_seed(0, "extreme", 1) != noise_seed(0, "extreme", 0)


def test_a_store_written_before_evaluation_modes_is_upgraded_without_losing_episodes(tmp_path):
    import sqlite3

    from bench.run.store import Store

    path = tmp_path / "results.sqlite"
    with sqlite3.connect(path) as db:  # the schema of the first landing: no mode column
        db.execute(
            "CREATE TABLE episodes (job_id TEXT NOT NULL, split TEXT NOT NULL, idx INTEGER NOT NULL, "
            "episode_return REAL NOT NULL, length INTEGER NOT NULL, params TEXT NOT NULL, physics TEXT NOT NULL, "
            "trace TEXT, PRIMARY KEY (job_id, split, idx))"
        )
        db.execute("INSERT INTO episodes VALUES ('j', 'train', 0, -5.0, 5, '{}', '{}', NULL)")
    store = Store(path)
    store.db.execute("INSERT INTO jobs (job_id, domain, agent, seed, config) VALUES ('j', 'nchain', 'sac', 0, '{}')")
    assert [(e["job_id"], e["return"]) for e in store.episodes()] == [("j", -5.0)]
    assert store.episodes("stochastic") == []
    store.db.execute("INSERT INTO episodes VALUES ('j', 'train', 0, -7.0, 7, '{}', '{}', NULL, 'stochastic')")
    assert [e["return"] for e in store.episodes("stochastic")] == [-7.0]
    store.close()


def test_a_worker_trains_on_one_thread_with_denormals_flushed():
    """Denormal Adam moments (units whose gradient stays zero) cost a long run 1.5x (docs/agents.md)."""
    import torch as th

    from bench.worker.evaluation import worker_torch

    threads = th.get_num_threads()
    try:
        th.set_flush_denormal(False)  # torch's default (an in-process job earlier in this session sets it)
        assert th.tensor([1e-40]).mul(1.0).item() != 0.0
        worker_torch()
        assert th.get_num_threads() == 1
        assert th.tensor([1e-40]).mul(1.0).item() == 0.0
    finally:
        th.set_flush_denormal(False)
        th.set_num_threads(threads)
