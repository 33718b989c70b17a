"""Suites share the paper's protocol settings through ``extends``, and resolve as if they were written out."""

from importlib import resources

import pytest

from bench.plan.suite import list_suites, load_suite, resolve

PART = (resources.files("bench.suites") / "_paper-agents.toml").read_text()
EXTENDS = 'extends = "paper-agents"'


@pytest.mark.parametrize("name", ["paper", "cross-sim", "dm-control"])
def test_a_suite_extending_the_paper_part_is_the_suite_with_the_part_written_out(name, tmp_path):
    text = (resources.files("bench.suites") / f"{name}.toml").read_text()
    line = next(line for line in text.splitlines() if line.startswith(EXTENDS))
    written_out = tmp_path / f"{name}.toml"
    written_out.write_text(text.replace(line, PART))
    assert load_suite(name) == load_suite(str(written_out))
    assert resolve(load_suite(name)).hash == resolve(load_suite(str(written_out))).hash  # runs and boards keep theirs


def test_a_shared_part_is_not_a_suite():
    assert "_paper-agents" not in list_suites() and "paper-agents" not in list_suites()


def test_a_suites_own_values_win_key_by_key(tmp_path):
    (tmp_path / "mine.toml").write_text(
        'name = "mine"\nextends = "paper-agents"\ncheckpoints = 2\n[agent_defaults]\nbatch_size = 64\n'
        "[agents.sac]\n[domains.nchain]\nsteps = 100\n"
    )
    suite = load_suite(str(tmp_path / "mine.toml"))
    assert suite.checkpoints == 2 and suite.value_network is True
    assert suite.agent_defaults["batch_size"] == 64 and suite.agent_defaults["gamma"] == 0.99


def test_a_part_beside_the_suite_and_bad_parts(tmp_path):
    (tmp_path / "defaults.toml").write_text("trace = 1\n[agent_defaults]\ngamma = 0.9\n")
    body = "[agents.sac]\n[domains.nchain]\nsteps = 100\n"
    (tmp_path / "a.toml").write_text(f'name = "a"\nextends = "defaults.toml"\n{body}')
    suite = load_suite(str(tmp_path / "a.toml"))
    assert suite.trace == 1 and suite.agent_defaults == {"gamma": 0.9}
    (tmp_path / "b.toml").write_text(f'name = "b"\nextends = "nowhere"\n{body}')
    with pytest.raises(ValueError, match=r"extends 'nowhere' is neither a shipped part \(paper-agents\) nor a file"):
        load_suite(str(tmp_path / "b.toml"))
    (tmp_path / "part.toml").write_text("[domains.nchain]\nsteps = 5\n")
    (tmp_path / "c.toml").write_text(f'name = "c"\nextends = "part.toml"\n{body}')
    with pytest.raises(ValueError, match="may not set domains; a suite says those"):
        load_suite(str(tmp_path / "c.toml"))


def test_eval_episodes_sets_every_domains_draws_and_is_part_of_the_runs_identity():
    """``--eval-episodes N``: N draws per split on every domain, in a run of its own (never the suite's protocol)."""
    suite = load_suite("smoke")
    full, short = resolve(suite), resolve(suite, eval_episodes=1)
    assert {j.eval_episodes for j in short.jobs} == {1} and {j.eval_episodes for j in full.jobs} == {2}
    assert short.hash != full.hash and short.dirname != full.dirname
    assert [j.job_id for j in short.jobs] == [j.job_id for j in full.jobs]
    from bench.boards.schema import suite_hash

    assert suite_hash(short.resolved) != suite_hash(full.resolved)  # what `bench submit` checks: not the protocol
