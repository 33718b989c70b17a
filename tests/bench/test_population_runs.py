"""``bench run`` with the population trainer: grouping, identity, resume after SIGKILL, bad flags, memory, dry run."""

import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time

import pytest
import torch as th

from bench.plan.suite import Job, PopulationJob, load_suite, resolve
from bench.run import estimate, runner
from tests.bench.inprocess import cli
from tests.bench.test_bad_input import refused

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]
#: one population of 3 members, 2 chunks of 1,000 steps: long enough to be killed in the middle
ARGS = [
    "--suite",
    "smoke",
    "--domains",
    "pybullet/double_pendulum",
    "--agents",
    "clac",
    "--seeds",
    "3",
    "--scale",
    "10",
]


def bench(*args):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=600)


def report_json(run_dir):
    result = cli("report", str(run_dir), "--json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_built_in_agents_train_as_one_population_per_domain_and_agent():
    plan = resolve(load_suite("smoke"))
    units = plan.units()
    assert all(isinstance(u, PopulationJob) for u in units)
    assert sorted(u.job_id for u in units) == sorted(
        f"{d}-{a}-pop-s0-1" for d in ("nchain", "pybullet-double-pendulum") for a in ("sac", "clac", "mirl")
    )
    assert sorted(j.job_id for u in units for j in u.jobs) == sorted(j.job_id for j in plan.jobs)
    split = resolve(load_suite("smoke"), members_per_job=1).units()
    assert len(split) == len(plan.jobs) and all(len(u.jobs) == 1 for u in split)


def test_the_trainer_is_part_of_the_identity_and_sb3_keeps_the_old_one():
    population = resolve(load_suite("smoke"))
    sb3 = resolve(load_suite("smoke"), trainer="sb3")
    bf16 = resolve(load_suite("smoke"), precision="bf16")
    assert len({population.hash, sb3.hash, bf16.hash}) == 3
    assert "training" not in sb3.resolved  # the per-job path's runs and entries keep the hashes they had
    assert all(isinstance(u, Job) for u in sb3.units())
    assert population.resolved["training"] == {
        "trainer": {"sac": "population", "clac": "population", "mirl": "population"},
        "precision": "fp32",
        "device": "cpu",
        "members_per_job": None,
    }


def test_a_plug_in_agent_takes_the_per_job_path_beside_populations():
    plan = resolve(load_suite("smoke"), agents=["clac", "examples.td3_agent:make_agent"], domain_ids=["nchain"])
    kinds = {type(u).__name__ for u in plan.units()}
    assert kinds == {"Job", "PopulationJob"}
    assert plan.trainer("examples.td3_agent:make_agent") == "sb3"


PLUG_IN = "tests.bench.regularised_agent"


def test_the_trainer_is_chosen_by_what_an_agent_builds_not_by_its_name():
    """A RegularisedSAC subclass from outside the package trains as a population, named by its class or by a
    factory annotated with it; the same agent behind a factory that does not say what it builds, and an agent
    of another kind (TD3), take the per-job path."""
    agents = [
        f"{PLUG_IN}:QuadraticSAC",
        f"{PLUG_IN}:make_agent",
        f"{PLUG_IN}:make_unannotated",
        "examples.td3_agent:make_agent",
    ]
    plan = resolve(load_suite("smoke"), agents=agents, domain_ids=["nchain"])
    assert [plan.trainer(a) for a in agents] == ["population", "population", "sb3", "sb3"]
    with pytest.raises(ValueError, match="builds another kind of agent"):
        resolve(load_suite("smoke"), agents=agents[2:3], domain_ids=["nchain"], trainer="population")


def test_a_plug_in_regularised_sac_runs_as_a_population_from_bench_run(tmp_path):
    """``bench run`` with a plug-in RegularisedSAC subclass: one population per domain, trained and evaluated on
    every split, its policies kept as data (so its entries can be verified)."""
    args = ["--suite", "smoke", "--domains", "nchain", "--agents", f"{PLUG_IN}:QuadraticSAC", "--workers", "1"]
    population = cli("run", *args, "--out", str(tmp_path / "population"))
    assert population.returncode == 0, population.stderr
    (run_dir,) = (tmp_path / "population").iterdir()
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        (resolved,) = db.execute("SELECT resolved FROM runs").fetchone()
        jobs = db.execute("SELECT job_id, status FROM jobs").fetchall()
    assert json.loads(resolved)["training"]["trainer"] == {f"{PLUG_IN}:QuadraticSAC": "population"}
    assert jobs and all(status == "done" for _, status in jobs)
    assert sorted(p.name for p in (run_dir / "policies").iterdir()) == sorted(f"{j}.npz" for j, _ in jobs)
    scores = report_json(run_dir)["scores"]["deterministic"]["nchain"][f"{PLUG_IN}:QuadraticSAC"]
    assert set(scores) == {"train", "random", "extreme"} and all(c["n_seeds"] == 2 for c in scores.values())


def test_a_population_killed_mid_training_resumes_to_an_uninterrupted_runs_report(tmp_path, monkeypatch):
    clean = bench("run", *ARGS, "--out", str(tmp_path / "clean"))
    assert clean.returncode == 0, clean.stderr
    plan = resolve(load_suite("smoke"), domain_ids=["pybullet/double_pendulum"], agents=["clac"], seeds=3, scale=10.0)
    (unit,) = plan.units()
    # without a terminal (a log file), a run says what it will do and each checkpoint as it is written
    assert f"{tmp_path / 'clean' / plan.dirname}: 1 of 1 units to run (3 of 3 jobs), on 1 worker" in clean.stderr
    for line in (f"{unit.job_id}: checkpoint 1/2 at step 1000, ", f"{unit.job_id}: checkpoint 2/2 at step 2000, "):
        assert line in clean.stderr
    assert f"{unit.job_id}: trained; evaluating" in clean.stderr
    assert re.search(rf"^\d\d:\d\d:\d\d {unit.job_id}: checkpoint 2/2 ", clean.stderr, re.M)  # the time of day first
    run_dir = tmp_path / "killed" / plan.dirname
    proc = subprocess.Popen(
        [*BENCH, "run", *ARGS, "--out", str(tmp_path / "killed")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    first_chunk = run_dir / "checkpoints" / unit.job_id / "chunk-0"
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not first_chunk.exists():
        time.sleep(0.05)
    time.sleep(0.5)  # into the second chunk
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its worker, mid-training
    proc.wait()
    assert first_chunk.exists(), "the population never reached its first checkpoint"
    with sqlite3.connect(run_dir / "results.sqlite") as db:
        assert db.execute("SELECT count(*) FROM jobs WHERE status = 'done'").fetchone()[0] == 0
    check_dry_run_of_what_is_left(plan, unit, run_dir, tmp_path / "killed", monkeypatch)
    first_sitting = json.loads((first_chunk / "progress.json").read_text())["train_s"]
    resumed = bench("run", *ARGS, "--out", str(tmp_path / "killed"))
    assert resumed.returncode == 0, resumed.stderr
    assert first_sitting > 0 and "s with the earlier sittings')" in resumed.stderr
    with sqlite3.connect(run_dir / "results.sqlite") as db:  # each member's share of the unit's time
        walls = [w for (w,) in db.execute("SELECT wall_s FROM jobs")]
    assert len(walls) == 3 and sum(walls) > first_sitting  # both sittings' training, and the evaluation
    finished = estimate.estimate(plan, workers=1, rates=RATES, done=estimate.progress(plan, tmp_path / "killed"))
    assert finished["left"]["jobs_done"] == 3 and finished["left"]["steps_left"] == 0
    assert f"{unit.job_id}: resumed after checkpoint 1/2" in resumed.stderr
    assert "checkpoint 1/2 at" not in resumed.stderr and f"{unit.job_id}: checkpoint 2/2 at step 2000" in resumed.stderr
    assert report_json(run_dir) == report_json(tmp_path / "clean" / plan.dirname)
    (final,) = (run_dir / "checkpoints" / unit.job_id).iterdir()  # the buffers are freed once stored
    assert sorted(p.name for p in final.iterdir()) == ["digests.json", "progress.json", "state.pt"]


RATES = {"pybullet/double_pendulum": {"sb3": 10.0, "population fp32": 100.0, "population bf16": 50.0}}


def check_dry_run_of_what_is_left(plan, unit, run_dir, out, monkeypatch):
    """A run killed after its first chunk: the dry run reads its checkpoint and estimates only what is left."""
    done = estimate.progress(plan, out)
    assert done is not None and done.run_dir == run_dir and done.running is None
    assert done.trained == {unit.job_id: 3 * 1000} and done.jobs_done == 0  # 3 members, chunk 1 of 2 (1,000 steps)
    left = estimate.estimate(plan, workers=1, rates=RATES, done=done)["left"]
    assert left["steps_left"] == 3000 and left["wall_s"] == pytest.approx(3000 / 100.0)  # fp32's 100 member-steps/s
    lock = runner.RunDirectoryLock(run_dir)  # a `bench run` training there now
    try:
        assert estimate.progress(plan, out).running == str(os.getpid())
    finally:
        lock.release()
    monkeypatch.setattr(estimate, "calibrate", lambda plan, workers=1, cache=None, refresh=False: RATES)
    result = cli("run", *ARGS, "--out", str(out), "--dry-run", "--workers", "1")
    text = " ".join(result.stdout.split())
    assert result.returncode == 0, result.stderr
    for words in (
        "estimated wall time, population fp32: 1 min",  # the whole run: 6,000 member-steps at 100/s
        f"this run so far ({run_dir}): 0 of 3 jobs done; 3,000 of 6,000 training steps trained",
        "estimated wall time left: 30 s (3,000 steps in 1 unit, from their last checkpoints",
    ):
        assert words in text, text
    another = ["run", *ARGS[:-4], "--seeds", "2", "--scale", "10", "--out", str(run_dir), "--dry-run"]
    refused(*another, says=[f"holds run {plan.dirname}, not"])  # another run's directory: refused, as a run would


@pytest.mark.parametrize(
    "args, says",
    [
        (["--trainer", "jax"], ["unknown --trainer 'jax'", "known: population, sb3"]),
        (["--precision", "fp8"], ["unknown --precision 'fp8'", "known: fp32, bf16"]),
        (["--device", "tpu"], ["--device 'tpu'", "use cpu, cuda or cuda:N"]),
        (["--members-per-job", "0"], ["--members-per-job must be at least 1"]),
        (["--trainer", "sb3", "--precision", "bf16"], ["apply to the population trainer"]),
        (
            ["--trainer", "population", "--agents", "examples.td3_agent:make_agent"],
            ["builds another kind of agent", "--trainer sb3"],
        ),
    ],
)
def test_bad_trainer_flags_are_refused(args, says, tmp_path):
    refused("run", "--suite", "smoke", "--out", str(tmp_path), *args, says=says)
    assert not list(tmp_path.iterdir())  # refused before a run directory exists


@pytest.mark.skipif(th.cuda.is_available(), reason="this machine has CUDA")
def test_cuda_without_cuda_is_a_clear_error(tmp_path):
    refused("run", "--suite", "smoke", "--out", str(tmp_path), "--device", "cuda", says=["CUDA is not available"])


def test_buffers_that_do_not_fit_are_refused_with_the_need_and_the_fix():
    plan = resolve(load_suite("paper"), domain_ids=["nchain"])
    units = plan.units()
    assert [len(u.jobs) for u in units] == [48, 48, 48]
    need = runner.unit_memory(units[0])
    assert need == 48 * 1_000_000 * (2 * 5 + 1 + 2) * 4  # 48 members x 1M transitions of the 5-state chain
    runner.check_memory(units, 2, available=2 * need)  # fits
    with pytest.raises(ValueError, match=r"need 4\.6 GiB at once .*--members-per-job N"):
        runner.check_memory(units, 2, available=need)


def test_a_run_that_cannot_fit_is_refused_before_its_directory_exists(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "_available_memory", lambda: 1024)  # 1 KiB free: smoke buffers need more
    refused("run", "--suite", "smoke", "--out", str(tmp_path), says=["GiB is available", "--members-per-job N"])
    assert not list(tmp_path.iterdir())


def test_dry_run_prints_the_estimate_and_trains_nothing(tmp_path):
    result = cli("run", "--suite", "smoke", "--out", str(tmp_path), "--dry-run", "--workers", "2", "--recalibrate")
    text = " ".join(result.stdout.split())
    assert result.returncode == 0, result.stderr
    for words in (
        "12 jobs in 6 units",
        "measured now with 2 at once",  # the speed of a worker while the others train too
        "estimated wall time, sb3:",
        "estimated wall time, population fp32:",
    ):
        assert words in text, text
    assert "<- this run" in text
    plan = resolve(load_suite("smoke"))  # evaluation bounded too: every episode at the step limit
    episodes = sum(j.eval_episodes * len(j.splits) * len(j.eval_modes) for j in plan.jobs)
    assert f"evaluation: {episodes:,} episodes, at most {episodes * 1000:,} environment steps; at most" in text
    assert not list(tmp_path.iterdir())


def test_a_second_dry_run_reads_this_machines_cached_speeds_and_recalibrate_measures_again(tmp_path, monkeypatch):
    """Calibrated speeds are kept per machine, versions and settings: the same dry run again measures nothing.

    As on a CPU that emulates bf16, where a bf16 run's calibration measures a precision an fp32 run's did not (on
    a CPU with native bf16 both measure both, so their speeds are one cache entry:
    test_a_cpu_that_emulates_bf16_measures_it_only_for_a_bf16_run)."""
    import algos.population
    from bench.run import estimate

    monkeypatch.setattr(algos.population, "native_bf16", lambda *a: False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    args = ["run", "--suite", "smoke", "--domains", "nchain", "--out", str(tmp_path / "runs"), "--dry-run"]
    first = cli(*args, "--workers", "1")
    assert first.returncode == 0 and "measured now with 1 at once" in " ".join(first.stdout.split())
    assert (tmp_path / "cache" / "capbench" / "calibration.json").is_file()
    measured: list = []
    real = estimate._calibrate
    with monkeypatch.context() as patch:
        patch.setattr(estimate, "_calibrate", lambda *a, **k: measured.append(a) or real(*a, **k))
        again = cli(*args, "--workers", "1")
        text = " ".join(again.stdout.split())
        assert again.returncode == 0 and measured == [] and "--recalibrate measures again" in text
        wall = re.compile(r"estimated wall time, population fp32: [^<]*")
        assert wall.search(text).group() == wall.search(" ".join(first.stdout.split())).group()  # the same speeds
        assert cli(*args, "--workers", "1", "--recalibrate").returncode == 0 and len(measured) == 1
        assert cli(*args, "--workers", "1", "--scale", "2").returncode == 0 and len(measured) == 1  # same settings
        assert cli(*args, "--workers", "1", "--precision", "bf16").returncode == 0 and len(measured) == 2  # not


def test_a_cpu_that_emulates_bf16_measures_it_only_for_a_bf16_run(monkeypatch):
    import algos.population
    from bench.run import estimate

    monkeypatch.setattr(algos.population, "native_bf16", lambda *a: False)
    smoke = load_suite("smoke")
    assert estimate.measured_precisions(resolve(smoke)) == ("fp32",)
    assert estimate.measured_precisions(resolve(smoke, precision="bf16")) == ("fp32", "bf16")
    monkeypatch.setattr(algos.population, "native_bf16", lambda *a: True)
    assert estimate.measured_precisions(resolve(smoke)) == ("fp32", "bf16")


def test_members_evaluated_together_score_as_each_exported_model_alone(tmp_path):
    """The batched evaluation's episodes equal :func:`bench.worker.jobs.evaluate_agent` of each exported member."""
    from bench.worker import jobs

    plan = resolve(load_suite("smoke"), domain_ids=["nchain"], agents=["clac"], seeds=3)
    (unit,) = plan.units()
    trainer, _, _ = jobs.train(unit, tmp_path)
    models, envs = trainer.models, trainer.envs
    together = jobs.evaluate(trainer)
    for k, job in enumerate(unit.jobs):
        alone = jobs.evaluate_agent(models[k], job, envs[k])
        assert [(e["split"], e["idx"], e["return"], e["length"]) for e in together[k]] == [
            (e["split"], e["idx"], e["return"], e["length"]) for e in alone
        ]
        assert together[k] and all(e["error"] is None for e in together[k])


def test_dry_run_says_when_the_chosen_precision_is_the_slower_one_here():
    """Measured rates where bf16 trails fp32 (a CPU without bf16 units): the dry run says so, and why."""
    from bench.run import estimate

    plan = resolve(load_suite("smoke"), domain_ids=["pybullet/double_pendulum"], precision="bf16")
    rates = {"pybullet/double_pendulum": {"sb3": 24.0, "population fp32": 47.0, "population bf16": 21.0}}
    figures = estimate.estimate(plan, workers=2, rates=rates)
    assert figures["chosen"] == "population bf16"
    note = estimate.precision_note(figures, native=False)
    assert note is not None
    for words in ("bf16 trains slower here than fp32", "21 against 47", "no native bf16 units", "--precision fp32"):
        assert words in note, note
    assert "no native bf16" not in estimate.precision_note(figures, native=None)  # the cause only where known
    rates["pybullet/double_pendulum"]["population bf16"] = 90.0  # AMX: bf16 the faster, nothing to say
    assert estimate.precision_note(estimate.estimate(plan, workers=2, rates=rates), native=True) is None
    fp32 = resolve(load_suite("smoke"), domain_ids=["pybullet/double_pendulum"])
    assert estimate.precision_note(estimate.estimate(fp32, workers=2, rates=rates), native=True) is not None


def test_dry_run_says_when_it_measured_on_a_busy_machine():
    """Speeds measured beside other work are lower: the dry run says so when the load before it measured was
    above half the cores, and says nothing on an about idle machine."""
    from bench.run import estimate

    note = estimate.load_note(3.0, 2, 2)
    assert note is not None and "load average 3.0 on 2 cores" in note and "Rerun the dry run when it is idle" in note
    assert estimate.load_note(0.4, 2, 2) is None and estimate.load_note(1.0, 2, 2) is None  # at most half: idle
    assert estimate.load_note(9.0, 16, 16) is not None and estimate.load_note(7.9, 16, 16) is None


def test_dry_run_deals_each_trainer_the_units_it_would_run():
    """Whole-run wall times by hand: each trainer's rows deal the units that trainer would train to the workers.

    Smoke pendulum, 200 steps per job, 4 seeds, at 10 SB3 steps/s and 100 (fp32) or 50 (bf16) member-steps/s.
    """
    from bench.run import estimate

    one = ["pybullet/double_pendulum"]
    sb3 = resolve(load_suite("smoke"), domain_ids=one, agents=["sac", "clac"], seeds=4, trainer="sb3")
    wall = estimate.estimate(sb3, workers=4, rates=RATES)["wall_s"]
    assert wall["sb3"] == pytest.approx(2 * 200 / 10.0)  # 8 jobs of 20 s on 4 workers
    # as `--trainer population` would: one population of 4 seeds per agent (800 member-steps), two workers idle
    assert wall["population fp32"] == pytest.approx(800 / 100.0)
    assert wall["population bf16"] == pytest.approx(800 / 50.0)
    smoke = load_suite("smoke")
    halves = resolve(smoke, domain_ids=one, agents=["sac"], seeds=4, trainer="population", members_per_job=2)
    # another precision keeps the run's populations of 2 seeds: one of 400 member-steps per worker
    assert estimate.estimate(halves, workers=2, rates=RATES)["wall_s"]["population bf16"] == pytest.approx(400 / 50.0)
    # a plug-in agent trains per job under every trainer: its 4 jobs of 20 s outlast sac's population of 8 s
    plugin = resolve(smoke, domain_ids=one, agents=["sac", "bench.examples.td3_agent:make_agent"], seeds=4)
    figures = estimate.estimate(plugin, workers=2, rates=RATES)
    assert figures["chosen"] == "population fp32"
    assert figures["wall_s"]["population fp32"] == pytest.approx(48.0)  # 20 + 20 + 8 | 20 + 20
