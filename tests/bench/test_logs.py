"""``bench run --log tensorboard``: training curves as TensorBoard event files, read back by TensorBoard's reader
(the test extra installs tensorboard)."""

import sys

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from bench.results import report
from bench.worker import logs
from tests.bench import runs
from tests.bench.inprocess import cli


def scalars(folder) -> dict[str, list[tuple[int, float]]]:
    events = EventAccumulator(str(folder), size_guidance={"scalars": 0})  # 0: keep every event
    events.Reload()
    return {tag: [(e.step, e.value) for e in events.Scalars(tag)] for tag in events.Tags()["scalars"]}


@pytest.mark.slow
def test_a_smoke_run_writes_each_jobs_training_curve_and_logged_quantities(shared_run):
    run_dir = shared_run("smoke", runs.smoke)  # bench run --suite smoke --log tensorboard
    curves = report.load(run_dir)["curves"]
    jobs = sorted({c["job_id"] for c in curves})
    assert (
        sorted(p.name for p in (run_dir / "tensorboard").iterdir())
        == jobs
        == sorted(j["job_id"] for j in report.load(run_dir)["jobs"])
    )
    for job in jobs:
        found = scalars(run_dir / "tensorboard" / job)
        mine = [c for c in curves if c["job_id"] == job]
        # every training episode, point for point (event files hold float32)
        assert found["rollout/ep_rew"] == [(c["timestep"], np.float32(c["return"])) for c in mine]
        assert found["rollout/ep_len"] == [(c["timestep"], float(c["length"])) for c in mine]
        window = [np.mean([c["return"] for c in mine[max(0, i - 99) : i + 1]]) for i in range(len(mine))]
        assert [v for _, v in found["rollout/ep_rew_mean"]] == pytest.approx(window, rel=1e-6)  # SB3's last 100
        trained = {tag for tag in found if tag.startswith("train/")}
        assert {"train/actor_loss", "train/critic_loss"} <= trained, (job, trained)
        if "-clac-" in job or "-mirl-" in job:
            assert "train/mutual_information" in trained  # the information term the agent limits
        steps = [s for s, _ in found["train/critic_loss"]]
        assert steps == sorted(steps) and steps[0] >= 50  # from the first update (learning_starts) on


def test_a_resumed_job_purges_what_an_earlier_sitting_wrote_after_its_checkpoint(tmp_path):
    """A sitting killed at step 150 after a checkpoint at step 100: the next one starts its writer at 100, and the
    files then hold steps up to 100 from the first sitting and the rest from the second, each step once."""
    first = logs.TrainingLog(["tensorboard"], tmp_path, ["job"], steps=200)
    for step in range(10, 151, 10):
        first.episode(0, step, -1.0, 10)
    first.close()
    second = logs.TrainingLog(
        ["tensorboard"], tmp_path, ["job"], 200, timestep=100, curves=[[[s, -1.0, 10] for s in range(10, 101, 10)]]
    )
    for step in range(110, 201, 10):
        second.episode(0, step, -2.0, 10)
    second.close()
    found = scalars(tmp_path / "tensorboard" / "job")
    assert found["rollout/ep_rew"] == [(s, -1.0) for s in range(10, 101, 10)] + [(s, -2.0) for s in range(110, 201, 10)]
    # the window carries over the resume: the second sitting's means include the first sitting's episodes
    assert found["rollout/ep_rew_mean"][10] == (110, pytest.approx((10 * -1.0 - 2.0) / 11))


def test_no_log_writes_nothing_and_an_unknown_or_missing_logger_is_refused(tmp_path, monkeypatch):
    quiet = logs.TrainingLog([], tmp_path, ["job"], steps=100)
    quiet.episode(0, 10, -1.0, 10)
    quiet.close()
    assert not (tmp_path / "tensorboard").exists()
    refused = cli("run", "--suite", "smoke", "--log", "wandb", "--out", str(tmp_path / "runs"))
    assert refused.returncode == 2 and "unknown --log 'wandb'; known: tensorboard" in refused.stderr
    assert not (tmp_path / "runs").exists()  # before the run directory
    monkeypatch.setitem(sys.modules, "tensorboard", None)  # as if it were not installed
    missing = cli("run", "--suite", "smoke", "--log", "tensorboard", "--out", str(tmp_path / "runs"))
    assert missing.returncode == 2 and "pip install 'capbench[tensorboard]'" in missing.stderr, missing.stderr
    assert not (tmp_path / "runs").exists()
