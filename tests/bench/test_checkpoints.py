"""Checkpoints are data: resuming never runs code from a run directory, and a damaged one is set aside."""

import json
import os
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from bench.plan.suite import load_suite, resolve
from bench.worker import checkpoints, jobs

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

PLAN = resolve(load_suite("smoke"), seeds=1, agents=["mirl", "examples.td3_agent:make_agent"])
JOB = next(j for j in PLAN.jobs if j.job_id == "nchain-mirl-s0")


class Planted:
    """Unpickling this makes a folder: proof that a file was executed rather than read."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return os.mkdir, (self.marker,)


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """An uninterrupted run of the job, and its checkpoints (chunk-0 and chunk-1) to tamper with."""
    out = tmp_path_factory.mktemp("clean")
    return jobs.run_job(JOB.to_dict(), str(out)), out / "checkpoints" / JOB.job_id


def resume_with(tmp_path, source, change):
    """Copy the clean checkpoints, let ``change`` tamper with them, then run the job on them."""
    root = tmp_path / "checkpoints" / JOB.job_id
    shutil.copytree(source, root)
    change(root)
    return jobs.run_job(JOB.to_dict(), str(tmp_path)), root


def same_results(a, b):
    return a["steps"] == b["steps"] and a["curve"] == b["curve"] and a["episodes"] == b["episodes"]


def test_a_checkpoint_holds_tensors_arrays_and_json_only(clean):
    _, root = clean
    assert sorted(p.name for p in root.iterdir()) == ["chunk-0", "chunk-1"]
    for chunk in root.iterdir():
        assert sorted(p.name for p in chunk.iterdir()) == ["digests.json", "progress.json", "replay.npz", "state.pt"]
        torch.load(chunk / "state.pt", weights_only=True)
        with np.load(chunk / "replay.npz", allow_pickle=False) as replay:
            assert replay["observations"].shape[0] <= JOB.steps + 1  # the filled part, not 1e6 slots
        progress = json.loads((chunk / "progress.json").read_text())
        assert "class" not in progress and progress["attributes"]["generators"]  # MIRL's exploration generator


def test_a_planted_pickle_and_class_name_are_never_run(tmp_path, clean):
    result, source = clean
    marker = tmp_path / "pwned"

    def plant_old_format(root):  # the first landing's format: model.zip, replay.pkl, a class to import
        shutil.rmtree(root / "chunk-1")
        old = root / "chunk-0"
        shutil.rmtree(old)
        old.mkdir()
        (old / "replay.pkl").write_bytes(pickle.dumps(Planted(marker)))
        (old / "model.zip").write_bytes(b"PK")
        (old / "progress.json").write_text(json.dumps({"chunk": 0, "class": "os:system", "curve": []}))

    resumed, root = resume_with(tmp_path, source, plant_old_format)
    assert not marker.exists()
    assert same_results(resumed, result)  # started over, so exactly the clean run
    assert any("set aside" in n and "chunk-0" in n for n in resumed["notes"])
    assert any("starts over" in n for n in resumed["notes"])
    assert (root / "chunk-0.bad-0" / "replay.pkl").exists()  # kept for inspection, never read


def test_a_pickle_behind_a_valid_digest_is_refused_by_weights_only(tmp_path, clean):
    result, source = clean
    marker = tmp_path / "pwned"

    def plant(root):  # whoever can write the files can also recompute their digests
        chunk = root / "chunk-1"
        torch.save({"params": Planted(marker)}, chunk / "state.pt")
        digests = json.loads((chunk / "digests.json").read_text())
        digests["state.pt"] = checkpoints.sha256(chunk / "state.pt")
        (chunk / "digests.json").write_text(json.dumps(digests))

    resumed, _ = resume_with(tmp_path, source, plant)
    assert not marker.exists()
    assert same_results(resumed, result)  # resumed from chunk-0 and retrained chunk 1
    assert resumed["notes"][0].startswith(f"{JOB.job_id}: checkpoint chunk-1 set aside as chunk-1.bad-0")
    assert resumed["notes"][-1].endswith("resumed from the earlier checkpoint chunk-0")


def _rewrite(chunk, name, data):
    """Replace a checkpoint file and recompute its digest, as someone who edits a run directory can."""
    (chunk / name).write_bytes(data)
    digests = json.loads((chunk / "digests.json").read_text())
    digests[name] = checkpoints.sha256(chunk / name)
    (chunk / "digests.json").write_text(json.dumps(digests))


def _truncate_replay(chunk):
    _rewrite(chunk, "replay.npz", (chunk / "replay.npz").read_bytes()[:200])


def _edit_progress(change):
    def edit(chunk):
        progress = json.loads((chunk / "progress.json").read_text())
        change(progress)
        _rewrite(chunk, "progress.json", json.dumps(progress).encode())

    return edit


IMPOSSIBLE = {
    "truncated replay": (_truncate_replay, "it does not load: BadZipFile"),
    "infinite timesteps": (_edit_progress(lambda p: p.update(timesteps=float("inf"))), "timesteps inf"),
    "counter disagrees": (
        _edit_progress(lambda p: p["attributes"]["plain"].update(num_timesteps=10**12)),
        "the agent's counter: 1000000000000",
    ),
    "position past the end": (
        _edit_progress(lambda p: p["buffer"].update(pos=10**9)),
        "buffer position 1000000000",
    ),
    "negative training seconds": (_edit_progress(lambda p: p.update(train_s=-5.0)), "training seconds -5.0"),
    "no curves": (_edit_progress(lambda p: p.pop("curves")), "no training curve (curves)"),
    "a NaN in the curve": (
        _edit_progress(lambda p: p["curves"][0].append([5, float("nan"), 3])),
        "training-curve point",
    ),
}


@pytest.mark.parametrize("case", IMPOSSIBLE)
def test_a_checkpoint_that_passes_its_digest_but_cannot_be_is_set_aside(tmp_path, clean, case):
    """Digests catch damage, not edits: a checkpoint that fails to load or holds impossible values behind
    recomputed digests is set aside like a corrupt one, and the job resumes from the one before it."""
    result, source = clean
    change, says = IMPOSSIBLE[case]
    resumed, root = resume_with(tmp_path, source, lambda root: change(root / "chunk-1"))
    assert resumed["notes"][0].startswith(f"{JOB.job_id}: checkpoint chunk-1 set aside as chunk-1.bad-0"), resumed
    assert says in resumed["notes"][0], resumed["notes"][0]
    assert same_results(resumed, result)
    assert (root / "chunk-1.bad-0").is_dir()


def test_a_damaged_checkpoint_falls_back_to_the_one_before(tmp_path, clean):
    result, source = clean

    def flip_a_byte(root):
        path = root / "chunk-1" / "replay.npz"
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(data))

    resumed, _ = resume_with(tmp_path, source, flip_a_byte)
    assert "replay.npz does not match its digest" in resumed["notes"][0]
    assert same_results(resumed, result)
    rerun = jobs.run_job(JOB.to_dict(), str(tmp_path))  # the next run finds a good checkpoint: no note
    assert rerun["notes"] == [] and same_results(rerun, result)


def test_an_outside_agent_resumes_exactly_too(tmp_path):
    (job,) = [j for j in PLAN.jobs if j.job_id.startswith("pybullet-double-pendulum-examples")]
    clean = jobs.run_job(job.to_dict(), str(tmp_path / "clean"))
    root = tmp_path / "clean" / "checkpoints" / job.job_id
    shutil.copytree(root, tmp_path / "resumed" / "checkpoints" / job.job_id)
    shutil.rmtree(tmp_path / "resumed" / "checkpoints" / job.job_id / "chunk-1")  # killed after chunk 0
    resumed = jobs.run_job(job.to_dict(), str(tmp_path / "resumed"))
    assert same_results(resumed, clean)


def test_a_finished_job_keeps_only_its_final_weights(tmp_path, clean):
    _, source = clean
    root = tmp_path / JOB.job_id
    shutil.copytree(source, root)
    checkpoints.drop_replay(root)
    assert sorted(p.name for p in (root / "chunk-1").iterdir()) == ["digests.json", "progress.json", "state.pt"]
    assert not (root / "chunk-0").exists()
    from bench.worker import trainers

    trainer, loaded = checkpoints.load_latest(root, trainers.builder(JOB))
    assert loaded.chunk == 1 and not loaded.notes and trainer.num_timesteps == JOB.steps


PRE_TRAINERS = Path(__file__).parent / "data" / "pre-trainers"  # written by capbench before issue 17


def test_a_population_run_directory_written_before_the_shared_trainers_resumes_to_the_same_numbers(tmp_path):
    """A population job killed after its first checkpoint by the earlier version resumes here to exactly the
    results that version gave uninterrupted (``pop-clean.json``, written by it)."""
    import json

    plan = resolve(load_suite("smoke"), seeds=2, domain_ids=["nchain"], agents=["mirl"], trainer="population")
    (unit,) = plan.units()
    shutil.copytree(PRE_TRAINERS / "pop", tmp_path / "run")
    resumed = jobs.run_population(unit.to_dict(), str(tmp_path / "run"))
    before = json.loads((PRE_TRAINERS / "pop-clean.json").read_text())
    for ours, theirs in zip(resumed["members"], before["members"], strict=True):
        assert ours["curve"] == theirs["curve"] and ours["steps"] == theirs["steps"]
        assert ours["episodes"] == theirs["episodes"]
    assert not any(m["notes"] for m in resumed["members"])


def test_a_per_job_checkpoint_from_before_the_shared_draws_resumes_and_says_what_that_means(tmp_path):
    plan = resolve(load_suite("smoke"), seeds=2, domain_ids=["nchain"], agents=["mirl"], trainer="sb3")
    job = plan.jobs[0]
    shutil.copytree(PRE_TRAINERS / "sb3", tmp_path / "run")
    resumed = jobs.run_job(job.to_dict(), str(tmp_path / "run"))
    assert resumed["steps"] == job.steps
    assert any("resumed" not in n and "neither version's uninterrupted run" in n for n in resumed["notes"])
    again = jobs.run_job(job.to_dict(), str(tmp_path / "fresh"))
    assert not again["notes"]
