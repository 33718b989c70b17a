"""The driver and its workers: one driver per run directory, workers that die with it, a job time limit,
and evaluation episodes that fail without taking the run down."""

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.plan.suite import load_suite, resolve
from bench.run.runner import RunDirectoryLock
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]
SMALL = ["--suite", "smoke", "--domains", "nchain", "--seeds", "1"]


def bench(*args):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=600)


def children(pid):
    """The live processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def alive(pid):
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_a_second_driver_on_the_same_run_directory_is_refused(tmp_path):
    plan = resolve(load_suite("smoke"), domain_ids=["nchain"], seeds=1, agents=["sac"])
    run_dir = tmp_path / plan.dirname
    run_dir.mkdir()
    lock = RunDirectoryLock(run_dir)  # as a running `bench run` holds it
    try:
        result = bench("run", *SMALL, "--agents", "sac", "--out", str(tmp_path))
        assert result.returncode == 2, result.stderr
        assert f"is in use by another `bench run` (PID {os.getpid()})" in result.stderr
        assert "Traceback" not in result.stderr
        assert not (run_dir / "results.sqlite").exists()  # it touched nothing
    finally:
        lock.release()
    assert bench("run", *SMALL, "--agents", "sac", "--out", str(tmp_path)).returncode == 0


def test_two_runs_started_together_one_runs_the_jobs(tmp_path):
    """The first run is busy by construction: its jobs wait on a gate the test opens only after the second
    run has been refused. Then the first run trains every job, and each exactly once."""
    gate, out = tmp_path / "gate", tmp_path / "runs"
    gate.mkdir()
    (gate / "closed").touch()
    args = [*SMALL, "--agents", "tests.bench.odd_agents:gated", "--seeds", "3", "--out", str(out)]
    env = {**os.environ, "CAPBENCH_TEST_GATE": str(gate)}
    first = subprocess.Popen([*BENCH, "run", *args], text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        deadline = time.monotonic() + 120
        while not (gate / "learned").exists() and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert (gate / "learned").exists(), "the first run never reached training"
        second = subprocess.run([*BENCH, "run", *args], capture_output=True, text=True, timeout=600, env=env)
        assert second.returncode == 2 and f"(PID {first.pid})" in second.stderr, second.stderr
    finally:
        (gate / "closed").unlink()
        _, err = first.communicate(timeout=600)
    assert first.returncode == 0, err
    assert sorted((gate / "learned").read_text().split()) == ["0", "1", "2"]  # every job trained once
    (run_dir,) = out.iterdir()
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        assert db.execute("SELECT status, count(*) FROM jobs GROUP BY status").fetchall() == [("done", 3)]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_workers_die_with_their_driver(tmp_path, sig):
    """Killed (SIGKILL) or asked to stop (SIGTERM, what `kill`, systemd and a batch scheduler send), the
    driver is gone within seconds even while its jobs run on, and its workers follow it."""
    driver = subprocess.Popen(
        [
            *BENCH,
            "run",
            *SMALL,
            "--agents",
            "tests.bench.odd_agents:hanging",
            "--seeds",
            "2",
            "--workers",
            "2",
            "--out",
            str(tmp_path),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while len(children(driver.pid)) < 3 and time.monotonic() < deadline:  # two workers + the resource tracker
            time.sleep(0.2)
        workers = children(driver.pid)
        assert len(workers) >= 3, workers
        time.sleep(3)  # the workers are inside the jobs now, which never end by themselves
        driver.send_signal(sig)
        driver.wait(timeout=10)
        deadline = time.monotonic() + 20
        while any(alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not any(alive(p) for p in workers), [p for p in workers if alive(p)]
    finally:
        if alive(driver.pid):
            os.killpg(driver.pid, signal.SIGKILL)


def test_a_job_past_its_time_limit_fails_and_the_others_finish(tmp_path):
    result = bench(
        "run", *SMALL, "--agents", "tests.bench.odd_agents:hanging,sac", "--job-timeout", "20", "--out", str(tmp_path)
    )
    assert result.returncode == 1, result.stderr
    assert "nchain-tests-bench-odd-agents-hanging-s0: the job ran longer than --job-timeout 20 s" in result.stderr
    assert "Traceback" not in result.stderr
    (run_dir,) = tmp_path.iterdir()
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        assert dict(db.execute("SELECT job_id, status FROM jobs")) == {
            "nchain-tests-bench-odd-agents-hanging-s0": "failed",
            "nchain-sac-s0": "done",
        }


def test_episodes_with_non_finite_actions_are_kept_as_failed_and_never_scored(tmp_path):
    agent = "tests.bench.odd_agents:nan_actions"
    result = bench("run", *SMALL, "--agents", f"{agent},sac", "--trace", "1", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    (run_dir,) = tmp_path.iterdir()
    assert "evaluated through the agent's own predict()" in (run_dir / "report.md").read_text()
    # the failed episode's trace shows where it broke: the NaN action at step 1 and the reason
    from bench.worker import traces

    data = traces.read(run_dir / "traces" / "nchain-tests-bench-odd-agents-nan-actions-s0.rrd")
    (failure,) = data["/extreme/episode/0/failure"]["steps"].values()
    assert "the agent's action at step 1 is [nan]" in failure["TextLog:text"]
    assert 1 in data["/extreme/episode/0/action"]["steps"]
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        failed = db.execute("SELECT split, reason, mode FROM failed_episodes").fetchall()
        scored = db.execute("SELECT mode, count(*) FROM episodes GROUP BY mode").fetchall()
    assert len(failed) == 3 * 2 * 2 and all("the agent's action at step 1 is [nan]" in r for _, r, _ in failed)
    assert {m for _, _, m in failed} == {"deterministic", "stochastic"}  # splits x draws x both modes
    assert dict(scored) == {"deterministic": 3 * 2, "stochastic": 3 * 2}  # SAC's episodes
    scores = json.loads(cli("report", str(run_dir), "--json").stdout)["scores"]
    assert list(scores["deterministic"]["nchain"]) == list(scores["stochastic"]["nchain"]) == ["sac"]
    assert "Failed evaluation episodes (12; not scored" in (run_dir / "report.md").read_text()
    refused = cli("submit", str(run_dir), "--name", "x", "--agent", agent, "--boards", str(tmp_path / "boards"))
    assert refused.returncode == 2 and "12 evaluation episodes of" in refused.stderr, refused.stderr


def test_a_non_finite_return_reaching_the_store_is_a_failed_episode(tmp_path):
    from bench.run.store import Store

    store = Store(tmp_path / "results.sqlite")
    episode = {"split": "train", "idx": 0, "length": 3, "params": {}, "physics": {}, "trace": None}
    store.record_result(
        {
            "job_id": "j",
            "steps": 1,
            "wall_s": 0.0,
            "curve": [],
            "episodes": [{**episode, "return": float("nan")}, {**episode, "idx": 1, "return": -3.0}],
        }
    )
    with sqlite3.connect(tmp_path / "results.sqlite") as db:
        assert db.execute("SELECT idx, reason FROM failed_episodes").fetchall() == [(0, "the return is nan")]
        assert db.execute("SELECT idx, episode_return FROM episodes").fetchall() == [(1, -3.0)]
