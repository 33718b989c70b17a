"""`bench reevaluate`: a board entry's kept policies evaluated under the suite's current protocol version, resumable,
submitted as a new entry that verify re-runs; the board then judges each protocol version's entries apart."""

import copy
import random
import shutil
from pathlib import Path

import pytest

from bench.boards import checks, reevaluate, schema, submission, tables, verification
from bench.run.store import Store

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

BOARDS = Path(__file__).resolve().parents[2] / "leaderboards"
DRAWS = 1  # per split, in this test: what is tested is the pairing, the resumption and the board, not the count


@pytest.fixture()
def small_current(monkeypatch):
    """The cross-sim suite's current version (2) with DRAWS draws per split: everything else as shipped."""
    real = schema.official_resolved

    def official(suite, version=None):
        found = real(suite, version)
        if suite == "cross-sim" and version in (None, 2):
            found = copy.deepcopy(found)
            for plan in found["domains"].values():
                plan["eval_episodes"] = DRAWS
        return found

    monkeypatch.setattr(schema, "official_resolved", official)


class Stop(Exception):
    pass


def test_reevaluation_resumes_submits_and_verifies(tmp_path, small_current, monkeypatch):
    board = tmp_path / "boards" / "cross-sim"
    board.mkdir(parents=True)
    for name in ("sac-mujoco-fp32", "clac-mujoco-fp32"):
        for suffix in (".json", ".policies.npz"):
            shutil.copy(BOARDS / "cross-sim" / f"{name}{suffix}", board / f"{name}{suffix}")
    entry_file = board / "sac-mujoco-fp32.json"

    run_task, calls = reevaluate.run_task, []

    def stops_after_two(*args):
        if len(calls) == 2:
            raise Stop  # the process dies with two tasks written
        calls.append(1)
        return run_task(*args)

    monkeypatch.setattr(reevaluate, "run_task", stops_after_two)
    with pytest.raises(Stop):
        reevaluate.reevaluate(entry_file, tmp_path / "runs")
    monkeypatch.setattr(reevaluate, "run_task", run_task)
    summary = reevaluate.reevaluate(entry_file, tmp_path / "runs")
    tasks = 5 * 2 * 3  # 5 groups of 4 seeds x 2 modes x 3 splits, one stretch of draws each
    assert (summary.tasks, summary.ran, summary.finished) == (tasks, tasks - 2, True)

    store = Store(summary.run_dir / "results.sqlite")
    try:
        resolved = store.run_info()["resolved"]
        episodes = store.episodes("deterministic") + store.episodes("stochastic")
        assert all(j["status"] == "done" for j in store.jobs())
    finally:
        store.close()
    assert (resolved["eval_pairing"], resolved["eval_batch"]) == ("start", 5)
    assert len(episodes) == 20 * 3 * 2 * DRAWS

    path = submission.submit(summary.run_dir, "sac-mujoco-paired", root=tmp_path / "boards")
    new = schema.Entry.model_validate_json(path.read_text())
    old = schema.Entry.model_validate_json(entry_file.read_text())
    assert new.training == old.training  # claim 3's summary is the entry's: the policies' own training
    assert schema.entry_version(new) == 2 and schema.entry_version(old) == 1
    # the board holds together (every entry's data checks); the new entry's policies re-run to its numbers (the
    # shipped entries' re-runs are `bench leaderboard verify cross-sim`'s, not this test's: minutes of episodes)
    read, unreadable = checks.read_board(tmp_path / "boards", "cross-sim")
    entries, problems = verification.checked_entries(
        "cross-sim", schema.official_resolved("cross-sim"), read, unreadable
    )
    assert problems == {} and set(entries) == {"sac-mujoco-fp32", "clac-mujoco-fp32", "sac-mujoco-paired"}
    again = verification.rerun(board, entries["sac-mujoco-paired"], 1, random.Random(3))
    assert again.problems == [] and again.episodes >= 20 * 3 * 2  # every seed, split and mode

    # the board's claims never mix the versions: the protocol-1 pair is a group, the lone protocol-2 SAC is not
    groups = tables.paper_groups("cross-sim", entries)
    assert [g.version for g in groups] == [1]
    assert "sac-mujoco-paired" not in groups[0].label
    # and its tables rank each version's entries apart, the current version first
    view = tables.board("cross-sim", entries, "extreme.iqm")
    rows = [(r.rank, r.name, r.checked) for r in view.tables["mujoco/double_pendulum"]]
    assert rows[0][:2] == (1, "sac-mujoco-paired") and rows[0][2].endswith("protocol 2 (paired draws)")
    assert sorted(r[0] for r in rows[1:]) == [1, 2]
    assert all(r[2].endswith("protocol 1 (each split's own draws)") for r in rows[1:])
