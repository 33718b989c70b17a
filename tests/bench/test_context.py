"""Context visible (``observe_params``): the factors in force at the end of the observation, from reset to the end."""

import subprocess
import sys

import pytest

import domains
from bench.plan.suite import load_suite, resolve
from bench.worker import policies

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]

SUITE = """
name = "smoke-context"
seeds = 1
checkpoints = 2
observe_params = true
[agent_defaults]
policy_kwargs = { net_arch = [32, 32] }
batch_size = 32
learning_starts = 50
[agents.sac]
[domains."pybullet/double_pendulum"]
steps = 150
eval_episodes = 2
[domains.nchain]
steps = 100
eval_episodes = 1
observe_params = false
"""


def test_the_suite_key_reaches_each_domains_jobs_and_the_runs_identity(tmp_path):
    path = tmp_path / "context.toml"
    path.write_text(SUITE)
    plan = resolve(load_suite(str(path)))
    seen = {j.domain: j.observe_params for j in plan.jobs}
    assert seen == {"pybullet/double_pendulum": True, "nchain": False}  # a domain's own key wins
    path.write_text(SUITE.replace("observe_params = true\n", ""))
    hidden = resolve(load_suite(str(path)))
    assert hidden.hash != plan.hash and not any(j.observe_params for j in hidden.jobs)
    assert "observe_params" not in hidden.jobs[0].to_dict()  # unset: a job stores (and hashes) as before


@pytest.mark.slow
def test_a_context_visible_run_trains_and_evaluates_on_the_factors_and_its_report_says_so(tmp_path):
    path = tmp_path / "context.toml"
    path.write_text(SUITE)
    result = subprocess.run(
        [*BENCH, "run", "--suite", str(path), "--out", str(tmp_path / "runs")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    pendulum = policies.read(run_dir, "pybullet-double-pendulum-sac-s0")
    chain = policies.read(run_dir, "nchain-sac-s0")
    plain = domains.make("pybullet/double_pendulum", seed=0).observation_space.shape[0]
    assert pendulum.obs_dim == plain + 4  # pole1_mass, pole2_mass, force, gravity
    assert chain.obs_dim == domains.make("nchain", seed=0).observation_space.shape[0]
    report = (run_dir / "report.md").read_text()
    assert "**Context visible** (`observe_params`)" in report
    assert "pybullet/double_pendulum: pole1_mass, pole2_mass, force, gravity" in report and "nchain:" not in report
