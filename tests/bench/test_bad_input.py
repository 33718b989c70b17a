"""Bad input to bench run: a clear message, exit 2, nothing stored lost."""

import sqlite3
import subprocess
import sys

import pytest

from bench.suite import load_suite, resolve

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]


def bench(*args):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=300)


def refused(*args, says):
    result = bench(*args)
    assert result.returncode == 2, (result.returncode, result.stderr)
    for words in says:
        assert words in result.stderr, result.stderr
    assert "Traceback" not in result.stderr
    return result


def test_unknown_suite():
    refused("run", "--suite", "papre", says=["unknown suite 'papre'", "known: cross-sim, paper, quick, smoke"])


def test_unknown_agent():
    refused("run", "--suite", "smoke", "--agents", "clac,ppo", says=["unknown agent 'ppo'", "known: clac, sac, mirl"])


def test_unknown_domain_of_the_suite():
    refused("run", "--suite", "smoke", "--domains", "pybullet/ant", says=["'pybullet/ant' not in suite 'smoke'"])


def test_unknown_executor():
    refused(
        "run", "--suite", "smoke", "--executor", "slurm", "--out", "/tmp/capbench-x", says=["unknown executor 'slurm'"]
    )


@pytest.mark.parametrize(
    "text, says",
    [
        (
            'name = "x"\n[agents.sac]\n[domains.nchain]\nsteps = 10\nstepz = 3\n',
            ["domains.nchain.stepz (line 5): unknown key"],
        ),
        (
            'name = "x"\n[agents.sac]\n[domains.nchain]\nsteps = -10\n',
            ["domains.nchain.steps (line 4)", "greater than 0"],
        ),
        ('name = "x"\n[agents.sac]\n[domains.ant]\nsteps = 10\n', ["(line 3): unknown domain 'ant'"]),
        ('name = "x"\n[agents.sac]\n[domains.nchain\nsteps = 10\n', ["is not valid TOML", "line 3"]),
        ('name = "x"\n[domains.nchain]\nsteps = 10\n', ["agents", "Field required"]),
        (
            'name = "x"\n[agents.sac]\n[domains.nchain]\nsteps = 10\nsplits = ["train", "hard"]\n',
            ["unknown split 'hard'"],
        ),
    ],
)
def test_malformed_suites(tmp_path, text, says):
    path = tmp_path / "suite.toml"
    path.write_text(text)
    refused("run", "--suite", str(path), says=says)


def test_unwritable_out(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    refused("run", "--suite", "smoke", "--out", str(blocker / "runs"), says=["cannot write the run directory"])


def test_a_run_directory_from_a_different_suite(tmp_path):
    small = ["--suite", "smoke", "--domains", "nchain", "--agents", "sac", "--seeds", "1"]
    first = bench("run", *small, "--out", str(tmp_path))
    assert first.returncode == 0, first.stderr
    (run_dir,) = tmp_path.iterdir()
    refused("run", "--suite", "smoke", "--out", str(run_dir), says=["holds run smoke-", "a different suite"])
    with sqlite3.connect(run_dir / "results.sqlite") as db:  # nothing stored was lost
        assert db.execute("SELECT count(*) FROM jobs WHERE status = 'done'").fetchone()[0] == 1


def test_overrides_are_part_of_the_identity():
    smoke = load_suite("smoke")
    base = resolve(smoke)
    assert resolve(smoke).hash == base.hash
    assert resolve(smoke, scale=0.5).hash != base.hash
    assert resolve(smoke, seeds=3).hash != base.hash
    assert resolve(smoke, agents=["clac"]).hash != base.hash
    assert len(resolve(smoke, seeds=3).jobs) == 2 * 3 * 3


def test_report_of_a_folder_that_is_not_a_run(tmp_path):
    refused("report", str(tmp_path), says=["is not a run directory"])
