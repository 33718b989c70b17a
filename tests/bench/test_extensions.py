"""More seeds of an entry: a run of ``--first-seed`` submitted with ``--extends``, verified on its own, ranked and
judged with its base as one entry; what cannot extend is refused at submit and left off a board."""

import json
import shutil

import pytest

from bench.boards import extensions, pages, schema, tables, verification
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains: not in the fast loop

AGENTS = ("clac", "sac")


def _run(out, *extra):
    result = cli("run", "--suite", "smoke", "--agents", ",".join(AGENTS), "--out", str(out), "--workers", "2", *extra)
    assert result.returncode == 0, result.stderr
    (run_dir,) = out.iterdir()
    return run_dir


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """The smoke suite's seeds 0-1 and, in a run of their own, seeds 2-3 of CLAC and SAC; the first run's entries
    on a board, the second's not yet."""
    tmp = tmp_path_factory.mktemp("extensions")
    base, more = _run(tmp / "base"), _run(tmp / "more", "--first-seed", "2")
    root = tmp / "leaderboards"
    for agent in AGENTS:
        result = cli("submit", str(base), "--name", agent, "--agent", agent, "--boards", str(root))
        assert result.returncode == 0, result.stderr
    return base, more, root


@pytest.fixture
def board(made, tmp_path):
    base, more, root = made
    return base, more, shutil.copytree(root, tmp_path / "leaderboards")


def _submit(more, root, agent, name, extends, *extra):
    args = ("submit", str(more), "--name", name, "--agent", agent, "--boards", str(root), "--extends", extends)
    return cli(*args, *extra)


def test_an_extension_verifies_alone_and_the_board_ranks_and_judges_it_with_its_base(board, monkeypatch):
    _, more, root = board
    for agent in AGENTS:
        result = _submit(more, root, agent, f"{agent}-more", agent)
        assert result.returncode == 0, result.stderr
    stored = json.loads((root / "smoke" / "sac-more.json").read_text())
    assert stored["extends"] == "sac"
    assert sorted(stored["per_seed"]["deterministic"]["nchain"]["train"]) == ["2", "3"]

    checked = verification.verify(root, "smoke", None, 0)  # every episode of all four files re-run
    assert checked.problems == {}
    assert set(checked.rerun) == {"clac", "sac", "clac-more", "sac-more"}

    shown = extensions.pooled(checked.entries)
    assert set(shown) == {"clac + clac-more", "sac + sac-more"}
    sac = shown["sac + sac-more"]
    assert sorted(sac.per_seed["deterministic"]["nchain"]["train"], key=int) == ["0", "1", "2", "3"]
    assert sac.scores["deterministic"]["nchain"]["train"].n_seeds == 4
    alone = [checked.entries[n].per_seed["deterministic"]["nchain"]["train"] for n in ("sac", "sac-more")]
    values = [v for seeds in alone for v in seeds.values()]
    assert sac.scores["deterministic"]["nchain"]["train"].mean == pytest.approx(sum(values) / 4)
    assert sac.trained_in == f"{checked.entries['sac'].run_hash}+{checked.entries['sac-more'].run_hash}"

    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))  # the claims, as a paper board has them
    result = cli("leaderboard", "show", "smoke", "--boards", str(root))
    assert result.returncode == 0, result.stderr
    shown_by_show = pages.render(root, "smoke", write=False)[0]  # what `show` prints its ranking from
    assert set(shown_by_show) == {"clac + clac-more", "sac + sac-more"}
    readme = (root / "smoke" / "README.md").read_text()
    assert "| sac + sac-more | sac | 4 |" in readme and "| sac | sac |" not in readme  # one row of 4 seeds
    heading = next(line for line in readme.splitlines() if line.startswith("## The paper's claims"))
    runs = sorted(checked.entries[n].run_hash for n in ("sac", "sac-more"))
    assert (
        f"clac + clac-more (clac), sac + sac-more (sac); population, fp32; paired by seed within runs {', '.join(runs)}"
        in heading
    )
    claim2 = next(c for c in tables.board_claims("smoke", shown)[0][1] if c["claim"] == 2)
    rows = [row for row in claim2["comparisons"] if row["versus"] in AGENTS]
    assert rows and all(row["n_seeds"] == 4 for row in rows)  # seeds 0-3 of both, paired by seed
    # and, kept beside (the plan's section 9), the claims on the first entries' own seeds
    headings = [line for line in readme.splitlines() if line.startswith("## The paper's claims")]
    first = checked.entries["sac"].run_hash
    before_label = f"(entries clac (clac), sac (sac); population, fp32; paired by seed within run {first}; their own"
    assert len(headings) == 2 and before_label + " seeds, before the extra seeds" in headings[1]
    extra = tables.board_extra("smoke", shown, checked.entries)
    (label, before), (_, pooled_plan) = extra["plan"][1], extra["plan"][0]
    assert label.endswith(tables.BEFORE_EXTRA_SEEDS)
    assert before != pooled_plan  # two seeds against four


def test_what_cannot_extend_is_refused_at_submit_naming_why(board):
    base, more, root = board
    cases = [
        ((more, root, "sac", "sac-more", "nobody"), "it extends 'nobody', which is not on the board"),
        ((more, root, "sac", "sac-more", "clac"), "its agent is"),
        ((base, root, "sac", "sac-again", "sac"), "adds seeds past the suite's 2"),
    ]
    for args, why in cases:
        result = _submit(*args)
        assert result.returncode != 0 and why in result.stderr, result.stderr
    plain = cli("submit", str(more), "--name", "sac-more", "--agent", "sac", "--boards", str(root))
    assert plain.returncode != 0 and "submit them with --extends naming it" in plain.stderr
    assert sorted(p.name for p in (root / "smoke").glob("*.json")) == ["clac.json", "sac.json"]  # nothing written


def test_an_extension_whose_base_is_gone_or_changed_is_left_off_the_board(board):
    _, more, root = board
    assert _submit(more, root, "sac", "sac-more", "sac").returncode == 0
    folder = root / "smoke"
    entry = json.loads((folder / "sac-more.json").read_text())
    (folder / "sac-more.json").write_text(json.dumps({**entry, "extends": "clac"}))  # another agent's entry
    checked = verification.verify(root, "smoke", 1, 0)
    assert "sac-more" not in checked.entries
    assert any("its agent is" in p for p in checked.problems["sac-more"])
    (folder / "sac-more.json").write_text(json.dumps(entry))
    (folder / "sac.json").unlink()  # the base gone: its extension cannot stand for it
    checked = verification.verify(root, "smoke", 1, 0)
    assert set(checked.entries) == {"clac"}
    assert checked.problems["sac-more"] == ["it extends 'sac', which is not on the board (or is left off it)"]
    result = cli("leaderboard", "show", "smoke", "--boards", str(root))
    assert result.returncode == 0 and "sac-more" in (folder / "README.md").read_text()  # listed as left off


def test_the_seed_rules_of_an_official_board():
    official = schema.official_resolved("smoke")
    domain = "nchain"
    assert schema.seed_problem({domain: (2, 0)}, official, "") == ""
    assert schema.seed_problem({domain: (5, 0)}, official, "") == ""  # more seeds from 0: one entry
    assert "the 'smoke' suite requires 2" in schema.seed_problem({domain: (1, 0)}, official, "")
    assert "inside the suite's 0-1" in schema.seed_problem({domain: (2, 1)}, official, "sac")
    assert "--extends" in schema.seed_problem({domain: (2, 2)}, official, "")
    assert schema.seed_problem({domain: (2, 2)}, official, "sac") == ""
