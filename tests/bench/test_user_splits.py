"""Splits and training ranges a suite defines: parsed and refused at load time, run end to end, reproducible."""

import json
import shutil
import subprocess
import sys

import pytest

from bench.plan.suite import load_suite, resolve
from bench.worker import jobs
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

SUITE = """
name = "user-splits"
seeds = 2
checkpoints = 2
eval_modes = ["deterministic", "stochastic"]

[agent_defaults]
policy_kwargs = { net_arch = [32, 32] }
batch_size = 32
learning_starts = 50

[agents.sac]
[agents.clac]

[split_ranges.wide]
force = [0.5, 1.5]
gravity = [0.8, 1.2]

[split_ranges.heavy]
pole2_mass = [[0.5, 0.7], [1.3, 1.5]]
gravity = 1.1

[domains."pybullet/double_pendulum"]
steps = 200
coef = 2.0
eval_episodes = 3
splits = ["train", "wide", "heavy", "extreme"]
train = "wide"
"""

WIDE = {"force": (0.5, 1.5), "gravity": (0.8, 1.2)}


@pytest.fixture(scope="module")
def suite_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("suite") / "user-splits.toml"
    path.write_text(SUITE)
    return path


@pytest.fixture(scope="module")
def run_dir(suite_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    result = cli("run", "--suite", str(suite_file), "--out", str(out), "--workers", "2")
    assert result.returncode == 0, result.stderr
    (path,) = out.iterdir()
    return path


def inside(value, union):
    return any(lo <= value <= hi for lo, hi in union)


def test_the_suites_splits_and_training_distribution_are_shown(suite_file):
    shown = cli("domains", "--suite", str(suite_file), "--json")
    assert shown.returncode == 0, shown.stderr
    domain = json.loads(shown.stdout)["pybullet/double_pendulum"]
    assert domain["trains_on"] == "wide"
    assert list(domain["splits"]) == ["train", "wide", "heavy", "extreme"]
    assert domain["splits"]["wide"]["force"] == [[0.5, 1.5]] and domain["splits"]["wide"]["pole1_mass"] == [[1.0, 1.0]]
    assert domain["splits"]["heavy"]["pole2_mass"] == [[0.5, 0.7], [1.3, 1.5]]
    assert domain["splits"]["heavy"]["gravity"] == [[1.1, 1.1]]
    table = cli("domains", "--suite", str(suite_file))
    assert table.returncode == 0 and "trains on wide" in " ".join(table.stdout.split())  # rich wraps the title


def test_a_run_trains_on_its_split_and_evaluates_on_the_suites_own(run_dir):
    report = (run_dir / "report.md").read_text()
    assert (
        "| pybullet/double_pendulum | 200 | 2 | 3 | train, wide, heavy, extreme | wide (domain-randomised) |" in report
    )
    assert "- **wide**: force [0.5, 1.5]; gravity [0.8, 1.2]" in report
    assert "- **heavy**: pole2_mass [0.5, 0.7] U [1.3, 1.5]; gravity 1.1" in report
    scores = json.loads(cli("report", str(run_dir), "--json").stdout)["scores"]
    for mode in ("deterministic", "stochastic"):
        assert set(scores[mode]["pybullet/double_pendulum"]["sac"]) == {"train", "wide", "heavy", "extreme"}
    import sqlite3

    db = sqlite3.connect(run_dir / "results.sqlite")
    rows = [json.loads(p) for (p,) in db.execute("SELECT params FROM episodes WHERE split = 'wide'")]
    assert len(rows) == 2 * 2 * 3 * 2  # agents x seeds x draws x modes
    for params in rows:
        assert inside(params["force"], [WIDE["force"]]) and inside(params["gravity"], [WIDE["gravity"]])
        assert params["pole1_mass"] == params["pole2_mass"] == 1.0  # not named: nominal
    heavy = [json.loads(p) for (p,) in db.execute("SELECT params FROM episodes WHERE split = 'heavy'")]
    assert all(inside(p["pole2_mass"], [(0.5, 0.7), (1.3, 1.5)]) and p["gravity"] == 1.1 for p in heavy)
    info = json.loads(db.execute("SELECT resolved FROM runs").fetchone()[0])
    assert info["domains"]["pybullet/double_pendulum"]["train"] == "wide"  # part of the run's identity
    assert info["split_ranges"]["wide"] == {"force": [[0.5, 1.5]], "gravity": [[0.8, 1.2]]}


DRAWS = """
import json, sys
from bench.plan.suite import load_suite, resolve
import domains

job = resolve(load_suite(sys.argv[1])).jobs[0]
env = domains.make(job.domain, split=job.split_of(job.train), seed=job.seed)
train = []
env.reset(seed=7)
for _ in range(4):
    train.append(env.reset()[1]["params"])
manifest = domains.eval_manifest(job.domain, job.split_of("wide"), 5, seed=0)
print(json.dumps({"train": train, "manifest": manifest}))
"""


def test_training_and_evaluation_draws_are_reproducible_across_processes(suite_file):
    def draws():
        result = subprocess.run(
            [sys.executable, "-c", DRAWS, str(suite_file)], capture_output=True, text=True, timeout=120
        )
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)

    first, second = draws(), draws()
    assert first == second
    forces = [d["force"] for d in first["train"]]
    assert len(set(forces)) == 4 and all(0.5 <= f <= 1.5 for f in forces)  # a new draw every training episode
    assert all(inside(d["gravity"], [WIDE["gravity"]]) for d in first["train"] + first["manifest"])


@pytest.mark.parametrize("trainer", ["population", "sb3"])
def test_domain_randomised_training_resumes_exactly(tmp_path, suite_file, trainer):
    plan = resolve(load_suite(str(suite_file)), agents=["sac"], trainer=trainer)
    (unit, *_) = plan.units()
    run = jobs.run_population if trainer == "population" else jobs.run_job
    clean = run(unit.to_dict(), str(tmp_path / "clean"))
    root = tmp_path / "clean" / "checkpoints" / unit.job_id
    shutil.copytree(root, tmp_path / "resumed" / "checkpoints" / unit.job_id)
    shutil.rmtree(tmp_path / "resumed" / "checkpoints" / unit.job_id / "chunk-1")  # killed after its first chunk
    resumed = run(unit.to_dict(), str(tmp_path / "resumed"))
    members = (lambda r: r["members"]) if trainer == "population" else (lambda r: [r])
    for a, b in zip(members(clean), members(resumed), strict=True):
        assert a["curve"] == b["curve"] and a["episodes"] == b["episodes"]


BAD = [
    ("friction = [0.5, 1.5]\ngravity = [0.8, 1.2]", "split_ranges.wide.friction: unknown parameter"),
    ("force = [1.5, 0.5]", "[1.5, 0.5] is inverted"),
    ("force = []", "must be a factor (0.8), a range [lo, hi]"),
    ("force = [0.5, inf]", "is not finite"),
    ("force = [0.0, 1.5]", "leaves the factors an engine takes"),
    ('force = "wide"', "must be a factor (0.8), a range [lo, hi]"),
]


@pytest.mark.parametrize(("ranges", "says"), BAD)
def test_a_bad_range_is_refused_at_load_time_naming_it(tmp_path, ranges, says):
    text = SUITE.replace("force = [0.5, 1.5]\ngravity = [0.8, 1.2]", ranges)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    result = cli("run", "--suite", str(path), "--dry-run")
    assert result.returncode == 2 and says in result.stderr, result.stderr
    assert "pybullet/double_pendulum" in result.stderr


@pytest.mark.parametrize(
    ("change", "says"),
    [
        (('train = "wide"', 'train = "tall"'), "train names split 'tall', which is neither built in"),
        (('"heavy", "extreme"]', '"heavy", "nope"]'), "splits names split 'nope'"),
        (("[split_ranges.heavy]", "[split_ranges.random]"), "'random' is a built-in split"),
        (("[split_ranges.heavy]\n", "[split_ranges.heavy]\n"), None),  # the unchanged suite loads
    ],
)
def test_unknown_and_shadowing_split_names_are_refused(tmp_path, change, says):
    path = tmp_path / "suite.toml"
    path.write_text(SUITE.replace(*change))
    if says is None:
        load_suite(str(path))
        return
    result = cli("run", "--suite", str(path), "--dry-run")
    assert result.returncode == 2 and says in result.stderr, result.stderr


def test_the_n_chain_does_not_take_a_training_split(tmp_path):
    path = tmp_path / "nchain.toml"
    path.write_text(
        'name = "n"\n[agents.sac]\n[domains.nchain]\nsteps = 100\ntrain = "random"\n'  # a built-in split
    )
    result = cli("run", "--suite", str(path), "--dry-run")
    assert result.returncode == 2 and "the N-chain's training distribution is its block resampling" in result.stderr


def test_the_shipped_suites_keep_their_protocol_hashes():
    # the keys added here enter a run's identity only when a suite sets them: the committed entries still match
    from pathlib import Path

    from bench.boards import checks, schema

    root = Path(__file__).resolve().parents[2] / "leaderboards"
    versions = set()
    for suite in ("quick", "paper"):
        entries, _ = checks.read_board(root, suite)
        for name, entry in entries.items():  # each against the protocol version it ran (paper: 1, and 2 since 12-23)
            version = schema.entry_version(entry)
            versions.add((suite, version))
            plan = resolve(load_suite(suite if version is None else f"{suite}@{version}"))
            assert "split_ranges" not in plan.resolved
            assert all("train" not in d for d in plan.resolved["domains"].values())
            # an entry of some of the suite's domains hashes those; an extension (more seeds of an entry: the
            # plan's 40 extra PyBullet seeds, `bench run --seeds 40 --first-seed 20`) hashes its own seeds
            domains = schema.ranked(entry)[0]
            resolved = (
                schema.with_seeds(plan.resolved, {d: (40, 20) for d in domains}) if entry.extends else plan.resolved
            )
            expected = schema.suite_hash(schema.restricted(resolved, domains))
            assert entry.suite_hash == expected, (suite, name)
    assert {("paper", 1), ("paper", 2)} <= versions


def test_a_run_with_its_own_splits_is_submitted_re_run_and_ranked_by_them(run_dir, tmp_path):
    boards = tmp_path / "boards"
    for agent in ("sac", "clac"):
        result = cli("submit", str(run_dir), "--name", agent, "--agent", agent, "--boards", str(boards))
        assert result.returncode == 0, result.stderr
    entry = json.loads((boards / "user-splits" / "sac.json").read_text())
    assert entry["protocol"]["split_ranges"]["heavy"]["pole2_mass"] == [[0.5, 0.7], [1.3, 1.5]]
    verified = cli("leaderboard", "verify", "user-splits", "--full", "--boards", str(boards))
    assert verified.returncode == 0, verified.stderr  # every episode, its own splits' draws among them, re-run
    assert "sac: 48 episodes re-run from its policies gave the stored returns" in verified.stderr
    shown = cli("leaderboard", "show", "user-splits", "--by", "wide.cvar10", "--boards", str(boards))
    assert shown.returncode == 0, shown.stderr
    readme = (boards / "user-splits" / "README.md").read_text()
    assert "| train iqm | wide iqm | heavy iqm | extreme iqm | wide gap | heavy gap | extreme gap |" in readme
    refused = cli("leaderboard", "show", "user-splits", "--by", "random.iqm", "--boards", str(boards))
    assert refused.returncode == 2 and "this board's entries have train, extreme, heavy, wide" in refused.stderr


def test_the_shipped_example_suite_loads_and_trains_on_its_own_split():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "suites" / "wide-training.toml"
    plan = resolve(load_suite(str(path)))
    job = plan.jobs[0]
    assert job.train == "wide" and job.split_of("wide").intervals == {"force": ((0.6, 1.4),), "gravity": ((0.8, 1.2),)}
