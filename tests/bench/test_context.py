"""Context visible (``observe_params``): the factors in force at the end of the observation, from reset to the end."""

import copy
import subprocess
import sys
from pathlib import Path

import pytest

import domains
from bench.boards import checks, schema, tables
from bench.plan.suite import load_suite, resolve
from bench.worker import policies
from tests.bench.inprocess import cli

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


def visible_copy(entry):
    """``entry`` as a context-visible run of the same protocol would be: the factors observed on its domains."""
    protocol = copy.deepcopy(entry.protocol)
    for plan in protocol["domains"].values():
        plan["observe_params"] = True
    return entry.model_copy(update={"protocol": protocol, "suite_hash": schema.suite_hash(protocol)})


def test_a_board_ranks_context_visible_entries_beside_hidden_ones_and_judges_their_claims_apart():
    root = Path(__file__).resolve().parents[2] / "leaderboards"
    read, _ = checks.read_board(root, "cross-sim")
    hidden = {n: e for n, e in read.items() if n.endswith("-pybullet-fp32-paired")}
    visible = {n.replace("-paired", "-seen"): visible_copy(e) for n, e in hidden.items()}
    entries = {**hidden, **visible}
    assert {schema.entry_version(e) for e in entries.values()} == {2}  # the same protocol version, seen or not
    assert schema.context_visible(visible["sac-pybullet-fp32-seen"].protocol) == ["pybullet/double_pendulum"]
    groups = tables.paper_groups("cross-sim", entries)
    assert [(g.version, tables.CONTEXT_VISIBLE in g.kind) for g in groups] == [(2, False), (2, True)]
    assert all(n.endswith("-seen") for n, _ in groups[1].chosen["pybullet/double_pendulum"].values())
    assert all(n.endswith("-paired") for n, _ in groups[0].chosen["pybullet/double_pendulum"].values())
    view = tables.board("cross-sim", entries, "extreme.iqm", {}, not_run=[], found_claims=[])
    rows = view.tables["pybullet/double_pendulum"]
    assert [r.rank for r in rows] == [1, 2, 3, 4, 5, 6]  # one ranking of both kinds, not one per kind
    assert [r.name.rsplit("-", 1)[0] for r in rows][::2] == [r.name.rsplit("-", 1)[0] for r in rows][1::2]  # twins
    assert all(r.checked.endswith(f"; {tables.CONTEXT_VISIBLE}") == r.name.endswith("-seen") for r in rows)


@pytest.mark.slow
def test_a_context_visible_run_of_a_shipped_suite_is_submitted_verified_and_marked(tmp_path):
    from importlib import resources

    text = (resources.files("bench.suites") / "smoke.toml").read_text()
    suite = tmp_path / "smoke.toml"  # the shipped smoke suite with the factors observed
    suite.write_text(text.replace('name = "smoke"\n', 'name = "smoke"\nobserve_params = true\n', 1))
    args = ["run", "--suite", str(suite), "--agents", "sac", "--domains", "pybullet/double_pendulum"]
    result = subprocess.run([*BENCH, *args, "--out", str(tmp_path / "runs")], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    boards = tmp_path / "boards"
    submitted = cli("submit", str(run_dir), "--name", "sac-seen", "--agent", "sac", "--boards", str(boards))
    assert submitted.returncode == 0, submitted.stderr
    verified = cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--sample", "1")
    assert verified.returncode == 0 and "1 entries verified" in verified.stderr, verified.stderr
    assert "re-run the stored returns" in verified.stderr or "gave the stored returns" in verified.stderr
    shown = cli("leaderboard", "show", "smoke", "--boards", str(boards))
    assert shown.returncode == 0, shown.stderr
    assert f"re-run; {tables.CONTEXT_VISIBLE} |" in (boards / "smoke" / "README.md").read_text()
