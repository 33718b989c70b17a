"""A job interrupted after any checkpoint resumes to exactly the results of an uninterrupted one."""

import pytest

from bench import checkpoints, jobs
from bench.suite import load_suite, resolve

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
        agent, _, _ = jobs.train(job, tmp_path / job.agent)
        hidden[job.agent] = agent.env.envs[0].unwrapped.hidden_values.tolist()
    assert hidden["sac"] == hidden["clac"] == hidden["mirl"]
    import domains

    assert hidden["sac"] != domains.make("nchain", seed=0).unwrapped.hidden_values.tolist()  # block 1 was resampled
