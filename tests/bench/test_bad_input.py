"""Bad input to bench run: a clear message, exit 2, nothing stored lost."""

import contextlib
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from bench.plan.suite import load_suite, resolve
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]


def bench(*args):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=300)


def refused(*args, says):
    """``bench ARGS`` must exit 2 with a message containing every one of ``says``, and no traceback.

    It runs in this process: a refusal happens before any work.
    """
    result = cli(*args)
    text = " ".join(result.stderr.split())  # rich wraps long lines: compare with white space folded
    assert result.returncode == 2, (result.returncode, text)
    for words in says:
        assert " ".join(words.split()) in text, text
    assert "Traceback" not in text
    assert "[bold red]" not in text  # capbench's own styling is applied, never printed as markup


def test_unknown_suite():
    refused(
        "run", "--suite", "papre", says=["unknown suite 'papre'", "known: cross-sim, dm-control, paper, quick, smoke"]
    )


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
            ["splits names split 'hard', which is neither built in (train, random, extreme)"],
        ),
        # strict types: once `seeds = true` ran 1 seed, `steps = "10"` 10 steps, 2**63 - 1 steps until killed
        ('name = "x"\nseeds = true\n[agents.sac]\n[domains.nchain]\nsteps = 10\n', ["seeds (line 2)", "integer"]),
        ('name = "x"\n[agents.sac]\n[domains.nchain]\nsteps = "10"\n', ["steps (line 4)", "valid integer"]),
        (
            'name = "x"\n[agents.sac]\n[domains.nchain]\nsteps = 9223372036854775807\n',
            ["steps (line 4)", "less than or equal to 1000000000"],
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


# --- the hostile-user pass: every bad input is one exit-2 message before any work, never a traceback ---

SMALL = 'name = "x"\n[agents.sac]\n[domains.nchain]\nsteps = 10\n'


@pytest.mark.parametrize(
    "text, says",
    [
        (SMALL.replace("[agents.sac]", "[agents.sac]\nlearning_rat = 1e-3"), ["'learning_rat'", "'learning_rate'"]),
        (SMALL.replace("[agents.sac]", "[agents.clac]\nmut_inf_coef = nan"), ["mut_inf_coef = nan", "finite"]),
        (SMALL.replace("[agents.sac]", "[agents.clac]\nmut_inf_coef = 'often'"), ["cannot be built", "'often'"]),
        (SMALL.replace("[agents.sac]", "[agents.sac]\npolicy_kwargs = { net_arch = 'wide' }"), ["cannot be built"]),
        (SMALL + "coef = inf\n", ["domains.nchain.coef (line 5)", "finite"]),
        (SMALL.replace('name = "x"', 'name = "x"\neval_seed = -1'), ["eval_seed (line 2)", "greater than or equal"]),
        (SMALL.replace('"x"', '"../../escaped"'), ["name (line 1): must be a plain name"]),
        (SMALL + "splits = []\n", ["domains.nchain.splits (line 5)", "at least one split"]),
        (SMALL + 'splits = ["train", "train"]\n', ["domains.nchain.splits (line 5)", "'train' more than once"]),
        # what the population trainer (the built-ins' default) does not implement: once every job failed in the workers
        (SMALL.replace("[agents.sac]", "[agents.sac]\ntrain_freq = 2"), ["train_freq", "use --trainer sb3"]),
        (SMALL.replace("[agents.sac]", "[agents.sac]\nuse_sde = true"), ["use_sde", "which gSDE does not draw"]),
        (SMALL.replace("[agents.sac]", "[agents.sac]\ngradient_steps = 0"), ["gradient_steps 0", "--trainer sb3"]),
        # limits once met only in the workers, after the run directory existed (and a ZeroDivisionError in --dry-run)
        (SMALL.replace("[agents.sac]", "[agents.sac]\nbatch_size = 0"), ["batch_size = 0 (must be at least 1)"]),
        (SMALL.replace("[agents.sac]", "[agents.sac]\nbuffer_size = 0"), ["buffer_size = 0 (must be at least 1)"]),
        (
            SMALL.replace("[agents.sac]", "[agents.sac]\ntarget_update_interval = 0"),
            ["target_update_interval = 0 (must be at least 1)"],
        ),
        (SMALL.replace("[agents.sac]", "[agents.sac]\ntau = -1.0"), ["tau = -1.0 (must be in (0, 1])"]),
        (
            'name = "x"\n[agents.sac]\n[split_ranges.unused]\nmystery = [0.5, 1.5]\n[domains.nchain]\nsteps = 10\n',
            ["[split_ranges] defines 'unused', which no domain evaluates or trains on"],
        ),
        (
            'name = "x"\n[agents.sac]\n'
            + "".join(f"[split_ranges.r{i}]\nforce = 1.1\n" for i in range(20_000))
            + "[domains.nchain]\nsteps = 10\n",
            ["20000 split ranges; a suite defines at most 64"],  # once validation hung past 120 s
        ),
    ],
)
def test_the_whole_plan_is_checked_before_the_first_job(tmp_path, text, says):
    path = tmp_path / "suite.toml"
    path.write_text(text)
    out = tmp_path / "runs"
    refused("run", "--suite", str(path), "--out", str(out), says=says)
    assert not out.exists()  # nothing started, nothing written
    refused("run", "--suite", str(path), "--out", str(out), "--dry-run", says=says)  # once a traceback or a pass


def test_a_setting_only_the_per_job_trainer_has_runs_there(tmp_path):
    path = tmp_path / "suite.toml"
    path.write_text(SMALL.replace("[agents.sac]", "[agents.sac]\ntrain_freq = 2"))
    result = cli("run", "--suite", str(path), "--trainer", "sb3", "--out", str(tmp_path / "runs"), "--dry-run")
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize(
    "args, says",
    [
        (["--scale", "inf"], ["--scale must be a finite positive number; got inf"]),
        (["--seeds", "100000000"], ["--seeds must be between 1 and 10000; got 100000000"]),  # once a hang
        (["--device", "cpu:7"], ["--device 'cpu:7': torch has one CPU device"]),
        (["--agents", ","], ["--agents ',' names nothing"]),  # once every agent ran
        (["--domains", " "], ["--domains ' ' names nothing"]),
        (["--scale", "nan"], ["--scale must be a finite positive number; got nan"]),
        (["--workers", "0"], ["--workers must be at least 1; got 0"]),
        (["--eval-episodes", "0"], ["--eval-episodes must be between 1 and 100,000 draws per split; got 0"]),
        (["--job-timeout", "0"], ["--job-timeout must be a positive number of seconds"]),
        (
            ["--agents", "tests.bench.odd_agents:make_agent,tests.bench.odd_agents:Make_agent"],
            ["would share the job id", "another name"],
        ),
    ],
)
def test_bad_options(tmp_path, args, says):
    refused("run", "--suite", "smoke", "--out", str(tmp_path / "runs"), *args, says=says)
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize(
    "args, literal",
    [
        (["run", "--suite", "smoke", "--agents", "sac,x[/]y"], "unknown agent 'x[/]y'"),
        (["run", "--suite", "smoke", "--agents", "[link=https://example.org]sac[/link]"], "[link=https://example.org]"),
        (["run", "--suite", "smoke", "--domains", "[/]"], "'[/]' not in suite 'smoke'"),
        (["run", "--suite", "[bold]mine[/].toml"], "[bold]mine[/].toml"),
        (["report", "runs/[/]"], "runs/[/]"),
        (["domains", "[red]ant"], "[red]ant"),
        (["leaderboard", "show", "[/]"], "the board (suite) name '[/]' is not a plain name"),
        (["leaderboard", "show", "x:b:y"], "the board (suite) name 'x:b:y' is not a plain name"),  # no emoji
    ],
)
def test_user_text_is_printed_as_text_never_as_markup(args, literal):
    refused(*args, says=[literal])


def test_an_error_message_is_plain_text_without_emoji(tmp_path):
    """``gravity=a:b:c`` was echoed as ``gravity=a🅱c``: rich read ``:b:`` as an emoji code."""
    path = tmp_path / "suite.toml"
    path.write_text(
        'name = "x"\n[agents.sac]\n[split_ranges.wide]\ngravity = "a:b:c"\n'
        '[domains."pybullet/double_pendulum"]\nsteps = 10\nsplits = ["train", "wide"]\n'
    )
    refused("run", "--suite", str(path), "--dry-run", "--out", str(tmp_path / "r"), says=["got 'a:b:c'"])


@pytest.mark.parametrize("command", [["run", "--suite", "smoke", "--dry-run"], ["sweep", "x", "--param", "force=1"]])
@pytest.mark.parametrize("workers", ["0", "-3"])
def test_workers_below_one_are_refused_everywhere(tmp_path, command, workers):
    result = cli(*command, "--workers", workers, "--out", str(tmp_path / "r"))
    text = " ".join(result.stderr.split())
    assert result.returncode == 2 and "--workers" in text and "Traceback" not in text, text
    assert not (tmp_path / "r").exists()


def test_a_store_whose_protocol_is_empty_is_a_message_not_a_traceback(tmp_path):
    small = ["--suite", "smoke", "--domains", "nchain", "--agents", "sac", "--seeds", "1"]
    first = bench("run", *small, "--out", str(tmp_path))
    assert first.returncode == 0, first.stderr
    (run_dir,) = tmp_path.iterdir()
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        db.execute("UPDATE runs SET resolved = '{}'")
    for args in (["report", str(run_dir)], ["sweep", str(run_dir), "--param", "force=1.1"]):
        refused(*args, says=["the run's protocol (runs.resolved) has no 'domains'", "edited or damaged"])


def test_domains_make_refuses_a_seed_that_is_not_a_non_negative_integer():
    import domains

    for seed in (1.5, -1, "0", True):
        with pytest.raises(ValueError, match="seed must be a non-negative integer"):
            domains.make("nchain", seed=seed)


@pytest.mark.parametrize("damage", ["garbage", "truncated"])
def test_a_damaged_results_store_is_a_clear_message_everywhere(tmp_path, damage):
    small = ["--suite", "smoke", "--domains", "nchain", "--agents", "sac", "--seeds", "1"]
    first = bench("run", *small, "--out", str(tmp_path), "--trace", "1")
    assert first.returncode == 0, first.stderr
    (run_dir,) = tmp_path.iterdir()
    store = run_dir / "results.sqlite"
    with sqlite3.connect(store) as db:
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    data = store.read_bytes()
    store.write_bytes(b"this is not a database" * 200 if damage == "garbage" else data[: len(data) // 2])
    for args in (
        ["report", str(run_dir)],
        ["run", *small, "--out", str(tmp_path), "--trace", "1"],
        ["trace", str(run_dir)],
        ["submit", str(run_dir), "--name", "x", "--boards", str(tmp_path / "boards")],
    ):
        refused(*args, says=[f"the results store '{store}' is damaged", "move the run directory aside"])


def test_block_warmup_needs_blocks(tmp_path):
    path = tmp_path / "suite.toml"
    path.write_text(SMALL + "block_warmup = true\n")
    refused("run", "--suite", str(path), says=["'block_warmup' needs 'blocks' > 1"])


def test_an_agent_module_that_raises_at_import_is_named_with_its_exception():
    refused(
        "run",
        "--suite",
        "smoke",
        "--agents",
        "tests.bench.raising_agent:make_agent",
        says=["importing module 'tests.bench.raising_agent' raised RuntimeError: this module is broken on purpose"],
    )


def test_paths_that_cannot_be_written_are_named(tmp_path):
    suite = tmp_path / "suite.toml"
    suite.write_text(SMALL)
    first = cli("run", "--suite", str(suite), "--out", str(tmp_path / "runs"))
    assert first.returncode == 0, first.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    missing = tmp_path / "no" / "such" / "folder" / "episodes.csv"
    refused("report", str(run_dir), "--csv", str(missing), says=["No such file or directory", str(missing)])
    a_file = tmp_path / "boards.txt"
    a_file.write_text("not a folder")
    refused(
        "submit", str(run_dir), "--name", "mine", "--boards", str(a_file), says=["Not a directory", "check the path"]
    )
    assert a_file.read_text() == "not a folder"


def test_a_path_too_long_for_the_filesystem_is_named_not_a_traceback(tmp_path):
    long = tmp_path / ("a" * 300)  # one component past the 255-byte limit
    refused("run", "--suite", "smoke", "--out", str(long), says=["File name too long", "a" * 300])
    refused("report", str(long), says=["File name too long"])
    refused("submit", str(long), "--name", "x", says=["File name too long"])
    refused("leaderboard", "show", "quick", "--boards", str(long), says=["File name too long"])
    assert list(tmp_path.iterdir()) == []


@contextlib.contextmanager
def read_only(folder):
    """``folder`` made unwritable: ``chattr +i`` (which binds root too), else ``chmod`` for other users."""
    if os.geteuid() == 0:
        made = subprocess.run(["chattr", "+i", str(folder)], capture_output=True)
        if made.returncode != 0:
            pytest.skip(f"chattr +i is not available here ({made.stderr.decode().strip()}): root writes anywhere")
        try:
            yield
        finally:
            subprocess.run(["chattr", "-i", str(folder)], check=True)
    else:
        folder.chmod(0o555)
        try:
            yield
        finally:
            folder.chmod(0o755)


def test_a_read_only_board_folder_is_named_not_a_traceback(tmp_path):
    suite = tmp_path / "suite.toml"
    suite.write_text(SMALL)
    assert cli("run", "--suite", str(suite), "--out", str(tmp_path / "runs")).returncode == 0
    (run_dir,) = (tmp_path / "runs").iterdir()
    boards = tmp_path / "boards"
    assert cli("submit", str(run_dir), "--name", "mine", "--boards", str(boards)).returncode == 0
    (board,) = boards.iterdir()
    with read_only(board):
        refused("submit", str(run_dir), "--name", "other", "--boards", str(boards), says=[str(board), "check the path"])
        refused("leaderboard", "show", board.name, "--boards", str(boards), says=[str(board / "README.md")])
    assert sorted(p.name for p in board.iterdir()) == ["mine.json", "mine.policies.npz"]


def test_a_ray_address_nothing_answers_on_is_refused_in_seconds(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "runs"
    refused(
        "run",
        "--suite",
        "smoke",
        "--executor",
        "ray",
        "--address",
        "127.0.0.1:1",  # once over 150 s of Ray's own retries, deaf to SIGTERM
        "--out",
        str(out),
        says=["--address '127.0.0.1:1': no Ray cluster answers there", "ray start --head"],
    )
    assert not out.exists()
    refused("run", "--suite", "smoke", "--executor", "ray", "--address", "nowhere", says=["give host:port"])


def test_modules_in_the_working_directory_never_shadow_capbench_in_the_workers(tmp_path):
    (tmp_path / "bench.py").write_text("raise SystemExit('a bench.py of the user was imported instead of capbench')\n")
    (tmp_path / "my_agent.py").write_text(
        "from stable_baselines3 import TD3\n\n\ndef make(env, seed=0, **kw):\n"
        "    return TD3('MlpPolicy', env, seed=seed, learning_starts=20, policy_kwargs={'net_arch': [16]})\n"
    )
    args = ["run", "--suite", "smoke", "--domains", "nchain", "--seeds", "1", "--agents", "my_agent:make"]
    result = subprocess.run(
        [sys.executable, "-c", "from bench.cli import main; main()", *args, "--out", "runs"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONSAFEPATH": "1"},  # as the `bench` script: the working directory is not on the path
    )
    assert result.returncode == 0, result.stderr
    assert "0 failed" in result.stderr


@pytest.mark.parametrize(
    "args, says",
    [
        (["missing.json"], ["'missing.json' does not exist", "name a leaderboard entry by its path or as BOARD/NAME"]),
        (["paper/nope"], ["board 'paper'", "has no entry 'nope'; its entries: clac, clac-fp32"]),
        (["leaderboards/paper/sac.json"], ["a schema-1 entry", "only an entry with its policies is re-run"]),
        (["leaderboards/paper/sac-fp32.json", "--workers", "0"], ["--workers must be at least 1; got 0"]),
    ],
)
def test_reevaluate_refuses_what_it_cannot_rerun(tmp_path, args, says):
    root = Path(__file__).resolve().parents[2]
    named = [str(root / a) if a.endswith(".json") and a != "missing.json" else a for a in args]
    refused("reevaluate", *named, "--out", str(tmp_path / "runs"), says=says)
    assert not (tmp_path / "runs").exists()
