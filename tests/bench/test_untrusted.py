"""Run directories and boards are untrusted input: nothing capbench writes follows a link or leaves its folder."""

import shutil
import sqlite3

import pytest

from bench import safefs
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

RUN = ["--suite", "smoke", "--domains", "nchain", "--agents", "sac", "--seeds", "1"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("finished")
    result = cli("run", *RUN, "--out", str(out))
    assert result.returncode == 0, result.stderr
    (run_dir,) = out.iterdir()
    return run_dir


@pytest.fixture
def run_copy(finished, tmp_path):
    """A copy of a finished run, as someone might send it."""
    return shutil.copytree(finished, tmp_path / "sent" / finished.name)


@pytest.fixture
def precious(tmp_path):
    """A file of the user's that a planted link points at (think ~/.bashrc)."""
    target = tmp_path / "bashrc"
    target.write_text("export PATH=precious\n")
    return target


def refused(result, *says):
    text = " ".join(result.stderr.split())
    assert result.returncode == 2, (result.returncode, result.stdout, text)
    assert "Traceback" not in text
    for words in says:
        assert words in text, text


def plant(link, target):
    if link.is_dir() and not link.is_symlink():
        shutil.rmtree(link)
    elif link.exists() or link.is_symlink():
        link.unlink()
    link.symlink_to(target)


def test_carry_never_copies_what_a_policies_link_points_at(run_copy, precious, tmp_path):
    (policy,) = (run_copy / "policies").iterdir()
    plant(policy, precious)  # carried on, the user's file would travel inside a copy that gets sent or committed
    refused(cli("carry", str(run_copy), str(tmp_path / "carried")), "holds a symbolic link", policy.name)
    assert not [p for p in (tmp_path / "carried").rglob("*") if p.is_file()]


@pytest.mark.parametrize("name", ["report.md", "suite.toml", ".lock", ".write-test", "results.sqlite-journal"])
def test_a_link_in_a_run_directory_is_refused_by_report_run_and_carry_its_target_untouched(run_copy, precious, name):
    plant(run_copy / name, precious)
    refused(cli("report", str(run_copy)), "holds a symbolic link", name, "remove it")
    refused(cli("run", *RUN, "--out", str(run_copy)), "holds a symbolic link", name)
    refused(cli("carry", str(run_copy), str(run_copy.parent / "carried")), "holds a symbolic link", name)
    assert not (run_copy.parent / "carried" / run_copy.name).exists()  # nothing was carried
    assert precious.read_text() == "export PATH=precious\n"


def test_a_linked_figures_folder_is_refused_and_the_folder_it_points_to_stays_empty(run_copy, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    plant(run_copy / "figures", elsewhere)
    refused(cli("report", str(run_copy)), "holds a symbolic link", "figures")
    assert list(elsewhere.iterdir()) == []


def test_a_link_between_files_of_the_run_is_refused_too(run_copy):
    store = (run_copy / "results.sqlite").read_bytes()
    plant(run_copy / "report.md", run_copy / "results.sqlite")  # a report written through it would wipe the store
    refused(cli("report", str(run_copy)), "holds a symbolic link")
    assert (run_copy / "results.sqlite").read_bytes() == store


def test_without_links_the_copy_reports_and_resumes_as_the_original(run_copy, finished):
    assert cli("report", str(run_copy)).returncode == 0
    assert (run_copy / "report.md").read_text() == (finished / "report.md").read_text()
    resumed = cli("run", *RUN, "--out", str(run_copy))
    assert resumed.returncode == 0, resumed.stderr


def test_board_names_are_plain_names(tmp_path):
    boards = tmp_path / "boards"
    (boards / "smoke").mkdir(parents=True)
    for suite in ("..", "../x", "smoke/..", "/etc"):
        refused(cli("leaderboard", "show", suite, "--boards", str(boards)), "not a plain name")
        refused(cli("leaderboard", "verify", suite, "--boards", str(boards)), "not a plain name")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["boards"]  # no README.md beside the boards


def test_a_store_whose_suite_name_is_a_path_cannot_submit_outside_the_boards(run_copy, tmp_path):
    with sqlite3.connect(run_copy / "results.sqlite") as db:
        db.execute("UPDATE runs SET suite = '../../escaped'")
    boards = tmp_path / "a" / "b" / "boards"
    refused(cli("submit", str(run_copy), "--name", "evil", "--boards", str(boards)), "'../../escaped'", "plain name")
    assert not (tmp_path / "escaped").exists() and not (tmp_path / "a" / "escaped").exists()


def test_a_write_replaces_a_planted_link_instead_of_following_it(tmp_path, precious):
    link = tmp_path / "out.md"
    link.symlink_to(precious)
    safefs.write_text(link, "new")
    assert not link.is_symlink() and link.read_text() == "new"
    assert precious.read_text() == "export PATH=precious\n"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary file left


def _snapshot(folder):
    return {p: (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize("name", ["traces", "results.sqlite", "figures", "report.md"])
@pytest.mark.parametrize(
    "command",
    [
        ["trace", "{run}", "--worst", "1"],
        ["sweep", "{run}", "--param", "force=0.9,1.1", "--episodes", "1"],
        ["report", "{run}"],
        ["run", *RUN, "--out", "{parent}"],
        ["carry", "{run}", "{parent}/carried"],
    ],
)
def test_every_writing_command_refuses_a_link_at_what_it_writes_and_nothing_outside_changes(
    run_copy, tmp_path, command, name
):
    """`bench trace --worst` once wrote its recording through a linked traces/, and `bench sweep` stored its
    episodes into a database outside the run through a linked results.sqlite. A link planted at each file and
    folder the commands write: every command refuses before it writes, and what the link points at is as before."""
    outside = tmp_path / "outside"
    outside.mkdir()
    real = run_copy / name
    moved = outside / name
    if real.exists():
        shutil.move(str(real), str(moved))  # the link points at the real thing, moved out of the run
    elif name in ("traces", "figures"):
        moved.mkdir()
    else:
        moved.write_text("the user's file\n")
    real.symlink_to(moved)
    before = _snapshot(outside)
    args = [a.format(run=run_copy, parent=run_copy.parent) for a in command]
    refused(cli(*args), "holds a symbolic link", name)
    assert _snapshot(outside) == before
