"""``bench run`` end to end on the smoke suite: scores, figures, a killed run resumed, Ray = local."""

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time

import pytest

import domains
from bench.plan.suite import load_suite, resolve
from bench.results import scoring
from tests.bench import runs
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]
SMOKE = resolve(load_suite("smoke"))


def bench(*args, **kwargs):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=600, **kwargs)


def db_versions(run_dir):
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        return db.execute("SELECT versions FROM runs").fetchone()[0]


def report_json(run_dir):
    result = cli("report", str(run_dir), "--json")
    assert result.returncode == 0, result.stderr
    out = json.loads(result.stdout)
    assert out["schema"] == 2
    return out


@pytest.fixture(scope="module")
def smoke_run(shared_run):
    run_dir = shared_run("smoke", runs.smoke)  # this module's own copy of the test run's one smoke run
    assert run_dir.name == SMOKE.dirname
    return run_dir, report_json(run_dir)


def test_smoke_scores_every_agent_domain_and_split(smoke_run):
    run_dir, report = smoke_run
    suite = load_suite("smoke")
    assert set(report) == {"schema", "scores", "effects"}  # no claims: smoke is not a paper suite
    pendulum = report["effects"]["deterministic"]["pybullet/double_pendulum"]["sac"]
    assert "4 random and extreme draws shared by its seeds" in pendulum["skipped"]  # 2 per split cannot fit 4
    scores = report["scores"]
    assert list(scores) == ["deterministic", "stochastic"]  # the mode is a level of its own, above the domains
    for table in scores.values():
        assert set(table) == set(suite.domains)
        for domain in suite.domains:
            assert set(table[domain]) == set(suite.agents)
            for agent in suite.agents:
                assert list(table[domain][agent]) == ["train", "random", "extreme"]
                for cell in table[domain][agent].values():
                    stats = {"mean", "std", "iqm", "ci_low", "ci_high", "gap", "n_seeds", *scoring.TAIL_STATS}
                    assert set(cell) == stats
                    assert cell["n_seeds"] == 2
                    assert cell["ci_low"] <= cell["iqm"] <= cell["ci_high"]
    assert scores["stochastic"] != scores["deterministic"]  # sampling changes the returns
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        assert db.execute("SELECT count(*) FROM jobs WHERE status = 'done'").fetchone()[0] == len(SMOKE.jobs)
        rows = db.execute(
            "SELECT params, physics FROM episodes e JOIN jobs j USING (job_id) WHERE j.domain = ? "
            "AND e.mode = 'deterministic'",
            ("pybullet/double_pendulum",),
        ).fetchall()
    assert len(rows) == 3 * 2 * 3 * 2  # agents x seeds x splits x draws
    manifest = domains.eval_manifest("pybullet/double_pendulum", "extreme", 2, seed=0)
    assert {json.dumps(json.loads(p), sort_keys=True) for p, _ in rows} >= {
        json.dumps(m, sort_keys=True) for m in manifest
    }
    params, physics = map(json.loads, rows[0])
    assert set(params) == set(physics) == {"pole1_mass", "pole2_mass", "force", "gravity"}


def test_report_and_figures(smoke_run):
    run_dir, _ = smoke_run
    report = (run_dir / "report.md").read_text()
    assert "Budget actually used" in report and "pybullet/double_pendulum" in report and "IQM" in report
    assert "unfinished" not in report
    assert "## Which parameter hurts\n" in report and "## Which parameter hurts (stochastic evaluation)" in report
    figures = sorted((run_dir / "figures").glob("*.png"))
    assert {f.name for f in figures} == {
        "nchain-training.png",
        "nchain-splits.png",
        "pybullet-double_pendulum-training.png",
        "pybullet-double_pendulum-splits.png",
    }
    for f in figures:
        data = f.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    assert (run_dir / "suite.toml").read_text().startswith("# smoke as resolved")


def test_the_run_directory_is_small_and_holds_no_pickles(smoke_run):
    run_dir, _ = smoke_run
    files = [p for p in run_dir.rglob("*") if p.is_file() and not p.name.endswith(("-wal", "-shm"))]  # sqlite's own
    assert sum(p.stat().st_size for p in files) < 100 * 2**20  # it was 826 MB with whole pickled 1e6-slot buffers
    assert not [p for p in files if p.suffix in (".pkl", ".zip", ".pickle")]
    units = SMOKE.units()  # the built-in agents' seeds train as populations, one checkpoint folder each
    assert sorted(p.name for p in (run_dir / "checkpoints").iterdir()) == sorted(u.job_id for u in units)
    for unit in units:  # a finished job keeps its final weights, not its replay buffer
        (final,) = (run_dir / "checkpoints" / unit.job_id).iterdir()
        assert final.name == f"chunk-{unit.jobs[0].chunks - 1}"
        assert sorted(p.name for p in final.iterdir()) == ["digests.json", "progress.json", "state.pt"]


def test_rerun_skips_finished_jobs(smoke_run):
    run_dir, scores = smoke_run
    result = cli("run", "--suite", "smoke", "--out", str(run_dir.parent))
    assert result.returncode == 0, result.stderr
    assert f"0 jobs run, {len(SMOKE.jobs)} already done" in result.stderr
    assert report_json(run_dir) == scores


def test_a_carried_run_is_its_finished_work_and_resumes_as_done(smoke_run, tmp_path):
    run_dir, scores = smoke_run
    result = cli("carry", str(run_dir), str(tmp_path))
    assert result.returncode == 0, result.stderr
    carried = tmp_path / SMOKE.dirname
    assert f"carried {len(SMOKE.jobs)} of {len(SMOKE.jobs)} jobs" in result.stdout
    names = sorted(p.relative_to(carried).as_posix() for p in carried.rglob("*") if p.is_file())
    policies = sorted(f"policies/{job.job_id}.npz" for job in SMOKE.jobs)
    assert names == sorted(["carry.json", "results.sqlite", "suite.toml", *policies])  # no checkpoints, no -wal
    manifest = json.loads((carried / "carry.json").read_text())
    assert manifest["run_hash"] == SMOKE.hash and manifest["jobs_done"] == len(SMOKE.jobs)
    assert manifest["versions"] == json.loads(db_versions(run_dir))  # what the run's identity needs to resume
    for name in policies:  # the policies travel byte for byte
        assert (carried / name).read_bytes() == (run_dir / name).read_bytes()

    # A damaged or edited copy is refused before anything resumes from it; an intact one resumes as done.
    for damage in ("policy", "store"):
        copy = tmp_path / damage / SMOKE.dirname
        shutil.copytree(carried, copy)
        if damage == "policy":
            data = bytearray((copy / policies[0]).read_bytes())
            data[-100] ^= 1
            (copy / policies[0]).write_bytes(bytes(data))
        else:
            with sqlite3.connect(copy / "results.sqlite") as db:
                db.execute("UPDATE episodes SET episode_return = episode_return + 1 WHERE idx = 0")
        if damage == "policy":  # what writes to the store checks the copy first: a resumed run, and a sweep
            refused = cli("run", "--suite", "smoke", "--out", str(copy.parent))
        else:
            refused = cli("sweep", str(copy), "--param", "force=0.9:1.1:2")
        assert refused.returncode == 2, refused.stderr
        named = policies[0] if damage == "policy" else "results.sqlite"
        assert named.split("/")[-1] in refused.stderr and "carry the run again" in refused.stderr
        assert (copy / "carry.json").exists()  # refused: still a carried copy, nothing trained
    resumed = cli("run", "--suite", "smoke", "--out", str(tmp_path))
    assert resumed.returncode == 0, resumed.stderr
    assert f"0 jobs run, {len(SMOKE.jobs)} already done" in resumed.stderr
    assert not (carried / "carry.json").exists() and (carried / "carried.json").exists()
    assert report_json(carried) == scores

    # Carrying again replaces the earlier copy of the same run; a folder of another run there is refused.
    again = cli("carry", str(carried), str(tmp_path / "again"))
    assert again.returncode == 0, again.stderr
    other = tmp_path / "other" / SMOKE.dirname
    shutil.copytree(tmp_path / "again" / SMOKE.dirname, other)
    with sqlite3.connect(other / "results.sqlite") as db:
        db.execute("UPDATE runs SET run_hash = 'someoneelse'")
    clash = cli("carry", str(run_dir), str(other.parent))
    assert clash.returncode == 2 and "is not a carried copy of this run" in clash.stderr
    assert cli("carry", str(tmp_path / "nothing"), str(tmp_path)).returncode == 2


def test_csv_export(smoke_run, tmp_path):
    run_dir, _ = smoke_run
    assert cli("report", str(run_dir), "--csv", str(tmp_path / "e.csv")).returncode == 0
    lines = (tmp_path / "e.csv").read_text().splitlines()
    assert lines[0].startswith("job_id,domain,agent,seed,split,idx,return,length,mode")
    assert len(lines) == 1 + len(SMOKE.jobs) * 3 * 2 * 2  # jobs x splits x draws x modes


def test_scores_csv_carries_every_cell_with_its_worst_case_and_cvar(smoke_run, tmp_path):
    import csv

    run_dir, scores = smoke_run
    assert cli("report", str(run_dir), "--scores-csv", str(tmp_path / "s.csv")).returncode == 0
    rows = list(csv.DictReader((tmp_path / "s.csv").open()))
    agents = {j.agent for j in SMOKE.jobs}
    assert len(rows) == 2 * 2 * len(agents) * 3  # modes x domains x agents x splits
    for row in rows:
        cell = scores["scores"][row["mode"]][row["domain"]][row["agent"]][row["split"]]
        assert float(row["cvar10"]) == cell["cvar10"] and float(row["worst_ci_high"]) == cell["worst_ci_high"]
        assert float(row["worst"]) <= float(row["cvar10"]) <= float(row["mean"]) + 1e-9  # 2 draws: both the worst


def test_killed_run_resumes_to_the_same_scores(smoke_run, tmp_path):
    _, clean = smoke_run
    store = tmp_path / SMOKE.dirname / "results.sqlite"
    proc = subprocess.Popen(
        [*BENCH, "run", "--suite", "smoke", "--out", str(tmp_path), "--workers", "2"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    done, deadline = 0, time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if store.exists():
            try:
                with sqlite3.connect(store) as db:
                    done = db.execute("SELECT count(*) FROM jobs WHERE status = 'done'").fetchone()[0]
            except sqlite3.OperationalError:  # the file exists a moment before its tables (seen on a loaded machine)
                pass
            if done >= 3:
                break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole process group: driver and workers, as a crash would
    proc.wait()
    assert 3 <= done < len(SMOKE.jobs), f"the kill came at {done} done jobs; the test needs a run in the middle"
    result = bench("run", "--suite", "smoke", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert report_json(tmp_path / SMOKE.dirname) == clean


@pytest.fixture
def ray_temp_dir(monkeypatch):
    """A short folder for the local Ray cluster's sessions, removed afterwards: Ray's socket paths under
    the test's own (deep) temporary directory would pass the 107-character limit of a Unix socket."""
    folder = tempfile.mkdtemp(prefix="capbench-ray-", dir="/tmp")
    monkeypatch.setenv("RAY_TMPDIR", folder)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def test_ray_executor_gives_the_same_scores_as_local(tmp_path, ray_temp_dir):
    pytest.importorskip("ray")
    args = ["--suite", "smoke", "--domains", "nchain", "--agents", "clac,sac"]
    local = bench("run", *args, "--out", str(tmp_path / "local"), "--workers", "2")
    ray = bench("run", *args, "--out", str(tmp_path / "ray"), "--executor", "ray", "--workers", "2")
    assert os.listdir(ray_temp_dir)  # the cluster's session went there, not to /tmp/ray
    assert local.returncode == 0, local.stderr
    assert ray.returncode == 0, ray.stderr
    (local_dir,) = (tmp_path / "local").iterdir()
    (ray_dir,) = (tmp_path / "ray").iterdir()
    assert local_dir.name == ray_dir.name  # the executor is not part of the run's identity
    assert report_json(local_dir) == report_json(ray_dir)


def test_a_failing_job_is_recorded_and_the_others_go_on(tmp_path):
    suite = tmp_path / "mixed.toml"
    suite.write_text(
        'name = "mixed"\nseeds = 1\n[agent_defaults]\nlearning_starts = 20\nbatch_size = 16\n'
        "[agents.sac]\n"
        '[agents."tests.bench.failing_agent:make_agent"]\n'
        "[domains.nchain]\nsteps = 40\neval_episodes = 1\n"
        '[domains."pybullet/double_pendulum"]\nsteps = 40\neval_episodes = 1\n'
    )
    result = bench("run", "--suite", str(suite), "--out", str(tmp_path / "runs"))
    assert result.returncode == 1
    assert "failed pybullet-double-pendulum-tests-bench-failing-agent-make-agent-s0" in result.stderr
    assert "this agent only knows the N-chain" in result.stderr and "Rerun the same command" in result.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        status = dict(db.execute("SELECT job_id, status FROM jobs"))
        (error,) = db.execute("SELECT error FROM jobs WHERE status = 'failed'").fetchone()
    assert sorted(status.values()) == ["done", "done", "done", "failed"]
    assert "Traceback" in error and "RuntimeError" in error
    reported = cli("report", str(run_dir))  # a partial report is allowed, and says so first
    says = "the run is unfinished: 1 of 4 jobs are not done (1 failed), so its scores and claims cover the finished"
    assert reported.returncode == 0 and says in " ".join(reported.stderr.split())
    assert says in (run_dir / "report.md").read_text().split("## Budget")[0]


def test_the_dm_control_suite_runs_end_to_end_at_smoke_size(tmp_path):
    """The shipped dm-control suite, scaled (--scale), with its draws per split cut to 2 (--eval-episodes) so that
    CI can run it."""
    from importlib import resources

    text = (resources.files("bench.suites") / "dm-control.toml").read_text()
    text = text.replace('name = "dm-control"', 'name = "dm-control-smoke"')
    assert 'extends = "paper-agents"' in text  # its own eval_modes wins over the part's (CI time)
    text = text.replace('extends = "paper-agents"', 'extends = "paper-agents"\neval_modes = ["deterministic"]')
    suite = tmp_path / "dm-control-smoke.toml"
    suite.write_text(text)
    args = ["--suite", str(suite), "--scale", "0.0003", "--seeds", "1", "--agents", "clac,sac", "--eval-episodes", "2"]
    result = bench("run", *args, "--out", str(tmp_path / "runs"), "--trace", "1")
    assert result.returncode == 0, result.stderr
    (run_dir,) = (tmp_path / "runs").iterdir()
    scores = report_json(run_dir)["scores"]
    assert list(scores) == ["deterministic"]
    scores = scores["deterministic"]
    assert set(scores) == {"dmc/ant", "dmc/double_pendulum"}
    for domain in scores:
        assert set(scores[domain]) == {"clac", "sac"}
        for splits in scores[domain].values():
            assert list(splits) == ["train", "random", "extreme"]
            assert all(0.0 <= s["mean"] <= 1000.0 for s in splits.values())  # dm_control: reward in [0, 1] x 1000
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        lengths = {n for (n,) in db.execute("SELECT length FROM episodes")}
        draws = {n for (n,) in db.execute("SELECT count(*) FROM episodes GROUP BY job_id, split")}
        steps = dict(db.execute("SELECT domain, max(steps) FROM jobs GROUP BY domain"))
    assert draws == {2}  # --eval-episodes 2 on every domain and split (the suite says 100 and 50)
    assert lengths == {1000}  # the suite's time limit, never an early end
    assert steps == {"dmc/ant": 300, "dmc/double_pendulum": 15}
    from bench.worker import traces

    data = traces.read(run_dir / "traces" / "dmc-ant-clac-s0.rrd")
    assert any(k.startswith("/extreme/episode/0/scene/bodies/") for k in data)


def _episode_returns(run_dir, seed):
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        rows = db.execute(
            "SELECT split, idx, mode, episode_return FROM episodes e JOIN jobs j ON e.job_id = j.job_id "
            "WHERE j.seed = ? ORDER BY split, idx, mode",
            (seed,),
        ).fetchall()
    assert rows
    return rows


@pytest.mark.parametrize("trainer", ["sb3", "population"])
def test_first_seed_trains_seed_k_as_a_run_numbered_from_0_does(tmp_path, trainer):
    """More seeds of a protocol (``--first-seed``) pair with an earlier run's by seed: seed 1 trained alone,
    numbered from 1, is seed 1 of a run of seeds 0-1, episode for episode (on the population path as a
    population of its own, members_per_job 1 on both sides)."""
    common = ["--suite", "smoke", "--domains", "nchain", "--agents", "sac", "--trainer", trainer, "--workers", "1"]
    if trainer == "population":
        common += ["--members-per-job", "1"]
    both, alone = tmp_path / "both", tmp_path / "alone"
    assert cli("run", *common, "--seeds", "2", "--out", str(both)).returncode == 0
    result = cli("run", *common, "--seeds", "1", "--first-seed", "1", "--out", str(alone))
    assert result.returncode == 0, result.stderr
    (both_dir,), (alone_dir,) = list(both.iterdir()), list(alone.iterdir())
    assert both_dir.name != alone_dir.name  # --first-seed is part of the run's identity
    assert "| nchain | 200 | 1 (1-1) |" in (alone_dir / "report.md").read_text()
    with sqlite3.connect(alone_dir / "results.sqlite") as db:
        assert [s for (s,) in db.execute("SELECT seed FROM jobs")] == [1]
    assert _episode_returns(alone_dir, 1) == _episode_returns(both_dir, 1)
    bad = cli("run", *common, "--first-seed", "-1", "--out", str(alone))
    assert bad.returncode != 0 and "--first-seed must be between 0" in bad.stderr + bad.stdout
