"""Faults a long run meets on real machines: a full disk, a Ray cluster that loses a node, a killed driver.

Each test makes the fault for real (a size-limited tmpfs mounted by the test; a Ray cluster of a head and two
worker nodes on this machine, one of them killed by the PID of its raylet) and checks what a user relies on:
a clear message, nothing finished lost, and a rerun that ends with the numbers an undisturbed run gives.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]
SMALL = ["--suite", "smoke", "--agents", "sac", "--seeds", "2", "--workers", "1"]


def bench(*args, env=None, timeout=600):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=timeout, env=env)


def scores(run_dir: Path) -> dict:
    done = cli("report", str(run_dir), "--json")
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)["scores"]


def jobs_done(run_dir: Path) -> int:
    import sqlite3

    with sqlite3.connect(run_dir / "results.sqlite") as db:
        return db.execute("SELECT COUNT(*) FROM jobs WHERE status = 'done'").fetchone()[0]


def mount_tmpfs(where: Path, kilobytes: int) -> None:
    where.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={kilobytes}k", "tmpfs", str(where)], capture_output=True, text=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a size-limited tmpfs here ({done.stderr.strip()}); the test needs root")


def umount(where: Path) -> None:
    subprocess.run(["umount", "-l", str(where)], capture_output=True, check=True)


@pytest.fixture
def undisturbed(tmp_path_factory):
    out = tmp_path_factory.mktemp("undisturbed")
    done = bench("run", *SMALL, "--out", str(out))
    assert done.returncode == 0, done.stderr
    (run_dir,) = out.iterdir()
    return run_dir


@pytest.mark.skipif(os.name != "posix" or os.geteuid() != 0, reason="mounting a tmpfs needs root")
def test_a_disk_that_fills_mid_run_fails_clearly_keeps_finished_jobs_and_resumes_to_the_same_numbers(
    undisturbed, tmp_path
):
    """The run's folder on a filesystem too small for all of it: the run stops with a message that names the
    full disk and says what to do, exit 2 and no traceback, every job it stored kept; with space freed, the same
    command finishes the run, and its numbers are the undisturbed run's."""
    final = sum(p.stat().st_size for p in undisturbed.rglob("*") if p.is_file()) // 1024
    disk = tmp_path / "disk"
    tried = []
    for share in (1.0, 1.1, 1.2, 1.3, 1.45, 1.6):  # a size at which some job finishes before the disk is full
        mount_tmpfs(disk, int(final * share))
        try:
            full = bench("run", *SMALL, "--out", str(disk))
            (run_dir,) = disk.iterdir()
            tried.append((share, full.returncode, jobs_done(run_dir)))
            if full.returncode != 0 and tried[-1][2] > 0:
                break
        except BaseException:
            umount(disk)
            raise
        umount(disk)
    else:
        pytest.fail(f"no size filled the disk mid-run (the run's files: {final} KB; share, exit, jobs done: {tried})")
    try:
        text = " ".join(full.stderr.split())
        assert full.returncode == 2, text
        assert "database or disk is full" in text or "No space left on device" in text, text
        assert "Every job already stored is kept" in text and "rerun the same command" in text, text
        assert "Traceback" not in text
        kept = jobs_done(run_dir)
        subprocess.run(["mount", "-o", "remount,size=65536k", str(disk)], check=True)  # space freed
        again = bench("run", *SMALL, "--out", str(disk))
        assert again.returncode == 0, again.stderr
        assert f"{kept} already done" in again.stderr
        assert scores(run_dir) == scores(undisturbed)
    finally:
        umount(disk)


@pytest.fixture
def ray_cluster():
    """A Ray cluster of a head (no CPUs: it schedules nothing) and two one-CPU worker nodes on this machine."""
    ray = pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    folder = tempfile.mkdtemp(prefix="capbench-ray-", dir="/tmp")  # a short path: Unix socket names are limited
    os.environ["RAY_TMPDIR"] = folder
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})
    workers = [cluster.add_node(num_cpus=1) for _ in range(2)]
    cluster.wait_for_nodes()
    try:
        yield cluster, workers
    finally:
        if ray.is_initialized():
            ray.shutdown()
        cluster.shutdown()
        os.environ.pop("RAY_TMPDIR", None)
        shutil.rmtree(folder, ignore_errors=True)


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen([*BENCH, *args], stdout=subprocess.DEVNULL, stderr=log.open("w"), start_new_session=True)


def _wait_for_checkpoints(out: Path, count: int, process: subprocess.Popen, log: Path, timeout: float = 600) -> None:
    """Until ``count`` jobs have written their first checkpoint (they are mid-training)."""
    deadline = time.monotonic() + timeout
    while len(list(out.glob("*/checkpoints/*/chunk-0"))) < count:
        assert process.poll() is None, log.read_text()
        assert time.monotonic() < deadline, f"no {count} checkpoints in {timeout} s: {log.read_text()}"
        time.sleep(0.05)


# 4,000 steps a job (--scale 20): long enough that both jobs are mid-training at once however the nodes' start-up
# staggers them (at the smoke suite's 200 a job trained in under a second on a fast CPU and was done, its first
# checkpoint folded into its last, before the other node's job had started)
RAY = ["--suite", "smoke", "--agents", "sac", "--seeds", "2", "--domains", "pybullet/double_pendulum", "--scale", "20"]


def test_a_ray_cluster_that_loses_a_node_mid_run_completes_to_the_local_numbers(ray_cluster, tmp_path):
    """Two jobs across a head and two one-CPU worker nodes. Once both are mid-training, one worker node's raylet
    is killed (by its PID): Ray starts its job again on the other node, where it resumes from its checkpoint, and
    the run completes with exactly the local executor's numbers, nothing failed. Then the driver is killed
    mid-run and the same command resumes the run to the same numbers."""
    cluster, workers = ray_cluster
    per_job = [*RAY, "--trainer", "sb3"]  # one job per unit: both nodes busy at once
    local = bench("run", *per_job, "--out", str(tmp_path / "local"), "--workers", "1")
    assert local.returncode == 0, local.stderr
    (local_dir,) = (tmp_path / "local").iterdir()
    args = ["run", *per_job, "--executor", "ray", "--address", cluster.address]
    out, log = tmp_path / "ray", tmp_path / "ray.log"
    driver = _start([*args, "--out", str(out)], log)
    try:
        _wait_for_checkpoints(out, 2, driver, log)
        raylet = workers[0].all_processes["raylet"][0].process
        os.kill(raylet.pid, signal.SIGKILL)  # the node is lost: its raylet, and with it the job it ran
        assert driver.wait(timeout=900) == 0, log.read_text()
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
    (run_dir,) = out.iterdir()
    assert "2 jobs run, 0 already done, 0 failed" in " ".join(log.read_text().split()), log.read_text()
    assert jobs_done(run_dir) == 2
    assert scores(run_dir) == scores(local_dir)

    # the driver killed mid-run (the remaining node trains both jobs in turn); the rerun resumes what is left
    out2, log2 = tmp_path / "ray2", tmp_path / "ray2.log"
    driver = _start([*args, "--out", str(out2)], log2)
    try:
        _wait_for_checkpoints(out2, 1, driver, log2)
        os.killpg(driver.pid, signal.SIGKILL)
        driver.wait(timeout=60)
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
    (run_dir2,) = out2.iterdir()
    again = bench(*args, "--out", str(out2))
    assert again.returncode == 0, again.stderr
    assert "0 failed" in again.stderr
    assert scores(run_dir2) == scores(local_dir)
