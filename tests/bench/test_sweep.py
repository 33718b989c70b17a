"""bench sweep: a finished run's policies over a grid of factors; resumable; breaking points by hand."""

import json
import math
import shutil
import sqlite3

import numpy as np
import pytest

from bench.boards import pages, submission, tables
from bench.results import breaking, scoring, sweep, sweep_report
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)


@pytest.fixture(scope="module")
def run_dir(shared_run):
    def build(out):
        result = cli("run", "--suite", "smoke", "--agents", "sac,clac", "--out", str(out), "--workers", "2")
        assert result.returncode == 0, result.stderr
        (path,) = out.iterdir()
        return path

    return shared_run("smoke-sac-clac", build)


@pytest.fixture
def fresh(run_dir, tmp_path):
    return shutil.copytree(run_dir, tmp_path / run_dir.name)


def strict_json(text):
    """JSON as a strict parser reads it: ``NaN`` and ``Infinity`` are not JSON."""
    return json.loads(text, parse_constant=lambda constant: pytest.fail(f"{constant} in --json's output"))


def stored(path):
    db = sqlite3.connect(path / "results.sqlite")
    try:
        return sorted(db.execute("SELECT job_id, mode, point, idx, episode_return, length FROM sweep_episodes"))
    finally:
        db.close()


def test_a_1d_and_a_2d_sweep_give_curves_heatmaps_breaking_points_and_json(fresh, tmp_path):
    one = cli("sweep", str(fresh), "--param", "gravity=0.5:1.5:3", "--param", "force=0.8,1.2", "--episodes", "2")
    assert one.returncode == 0, one.stderr
    assert "nchain has no gravity, force" in one.stderr and "not swept over it" in one.stderr  # a note, not an error
    # 2 agents x 2 seeds x (3 + 2 points) x 2 episodes x 2 modes
    assert len(stored(fresh)) == 2 * 2 * 5 * 2 * 2
    two = cli("sweep", str(fresh), "--param", "gravity=0.9,1.1", "--param", "pole2_mass=0.9,1.1", "--grid")
    assert two.returncode == 0, two.stderr
    report = strict_json(cli("report", str(fresh), "--json").stdout)
    pendulum = report["sweeps"]["deterministic"]["pybullet/double_pendulum"]["sac"]
    gravity = pendulum["1d"]["gravity"]
    assert [p["factor"] for p in gravity["points"]] == [0.5, 1.0, 1.5]
    assert all(
        p["n_seeds"] == 2 and p["episodes"] == 2 and p["ci_low"] <= p["mean"] <= p["ci_high"] for p in gravity["points"]
    )
    assert set(gravity["breaking"]) == {"below", "above"} and gravity["fraction"] == 0.5
    # a smoke run's policies at 0.5-1.5: some curve's side never falls below the line; beyond the range is null
    ends = [
        b[key]
        for agent in report["sweeps"]["deterministic"]["pybullet/double_pendulum"].values()
        for curve in agent["1d"].values()
        for b in curve["breaking"].values()
        for key in ("factor", "ci_low", "ci_high")
    ]
    assert None in ends and all(e is None or 0.5 <= e <= 1.5 for e in ends)
    grid = pendulum["2d"]["gravity,pole2_mass"]
    assert len(grid["points"]) == 4 and grid["points"][0]["episodes"] == 5  # the default episodes per point
    assert "nchain" not in report["sweeps"]["deterministic"]
    figures = {p.name for p in (fresh / "figures").iterdir()}
    assert {"pybullet-double_pendulum-sweep-gravity.png", "pybullet-double_pendulum-sweep-force.png"} <= figures
    assert "pybullet-double_pendulum-sweep-gravity-pole2_mass-sac.png" in figures
    # every evaluation mode the sweep ran is drawn: the stochastic curves and heatmaps too
    assert {"pybullet-double_pendulum-stochastic-sweep-gravity.png"} <= figures
    assert "pybullet-double_pendulum-stochastic-sweep-gravity-pole2_mass-sac.png" in figures
    assert all("kept" in p for p in gravity["points"]) and gravity["points"][1]["kept"] == 1.0  # its own nominal
    versus = gravity["points"][0]["versus"]  # sac against clac, on the same seeds and starts
    assert versus["agent"] == "clac" and versus["n_seeds"] == 2 and versus["ci_low"] <= versus["ci_high"]
    clac = report["sweeps"]["deterministic"]["pybullet/double_pendulum"]["clac"]["1d"]["gravity"]
    assert versus["difference"] == pytest.approx(gravity["points"][0]["kept"] - clac["points"][0]["kept"])
    assert "versus" not in clac["points"][0]
    md = (fresh / "report.md").read_text()
    assert "### pybullet/double_pendulum: breaking points" in md and "| sac | gravity |" in md
    assert "### pybullet/double_pendulum: kept at the ends of each range, paired against clac" in md
    assert "| parameter | factor | clac | sac | sac - clac |" in md
    sampled = md.split("## Sweeps (stochastic evaluation)")  # the sampled actions' breaking points too
    assert len(sampled) == 2 and "| sac | gravity |" in sampled[1]
    # a 2-D grid's numbers as a table, rows the second parameter, its cells under the breaking line marked
    section = sampled[0].split("### pybullet/double_pendulum / sac: gravity x pole2_mass (mean return across seeds")[1]
    rows = [line for line in section.split("\n### ")[0].splitlines() if line.startswith("|")]
    assert rows[0] == "| pole2_mass \\ gravity | 0.9 | 1.1 |" and [r.split(" | ")[0] for r in rows[2:]] == [
        "| 0.9",
        "| 1.1",
    ]
    means = {(pt["factors"]["gravity"], pt["factors"]["pole2_mass"]): pt["mean"] for pt in grid["points"]}
    assert rows[2].split(" | ")[1].rstrip("*") == f"{means[(0.9, 0.9)]:.1f}"
    csv_path = tmp_path / "sweep.csv"
    assert cli("report", str(fresh), "--sweep-csv", str(csv_path)).returncode == 0
    lines = csv_path.read_text().splitlines()
    assert lines[0] == "mode,domain,agent,sweep,mean,ci_low,ci_high,n_seeds,episodes,force,gravity,pole2_mass"
    assert len(lines) == 1 + 2 * 2 * (3 + 2 + 4)  # modes x agents x points


def test_a_killed_sweep_resumes_without_redoing_finished_points_and_agrees(fresh, run_dir, tmp_path):
    clean = shutil.copytree(run_dir, tmp_path / "clean")
    axes = [sweep.parse_axis("gravity=0.6:1.4:5")]
    whole = sweep.sweep(clean, axes, episodes=2, workers=1, batch=4, log=lambda line: None)
    assert whole.episodes_run == 2 * 2 * 5 * 2 * 2 and whole.failed == 0

    seen = []

    def stop_after_two_batches(line):
        seen.append(line)
        if sum("episodes/s" in s for s in seen) == 2:
            raise KeyboardInterrupt  # the process is killed between two batches

    with pytest.raises(KeyboardInterrupt):
        sweep.sweep(fresh, axes, episodes=2, workers=1, batch=4, log=stop_after_two_batches)
    partial = stored(fresh)
    assert 0 < len(partial) < whole.episodes_run
    rest = sweep.sweep(fresh, axes, episodes=2, workers=1, batch=4, log=lambda line: None)
    assert rest.episodes_run == whole.episodes_run - len(partial)  # nothing finished is run again
    assert stored(fresh) == stored(clean)  # and the result is the uninterrupted one, episode for episode
    again = sweep.sweep(fresh, [sweep.parse_axis("gravity=0.6,1.0,1.7")], episodes=2, workers=2)
    assert again.episodes_run == 2 * 2 * 1 * 2 * 2  # a second sweep adds only its new point (1.7)


def test_the_nominal_point_every_1d_curve_has_is_evaluated_once_and_stored_for_each(fresh):
    """gravity's and force's curves both hold 1.0, the same physics: each job runs it once, and both curves get
    its episodes. The N-chain, which redraws its values per point, shares nothing."""
    axes = [sweep.parse_axis("gravity=0.5:1.5:3"), sweep.parse_axis("force=0.8:1.2:3")]
    resolved = {"eval_modes": ["deterministic"]}
    jobs = [{"job_id": f"j{s}", "domain": "pybullet/double_pendulum", "agent": "sac", "seed": s} for s in (0, 1)]
    (task,) = sweep.plan_tasks(jobs, resolved, sweep.points(axes, False), 2, set())
    assert len(task.pairs) == 2 * 5  # 6 points a job, 5 of them run
    assert task.shared == tuple((j, '{"gravity":1.0}', '{"force":1.0}') for j in ("j0", "j1"))
    chain = [{**j, "domain": "nchain"} for j in jobs]
    chain_points = sweep.points([sweep.parse_axis("beta_a=0.5:1.5:3"), sweep.parse_axis("beta_b=0.5:1.5:3")], False)
    (task,) = sweep.plan_tasks(chain, resolved, chain_points, 2, set())
    assert not task.shared

    said = []
    summary = sweep.sweep(fresh, axes, episodes=2, workers=2, log=said.append)
    assert summary.episodes_run == summary.episodes_stored == 2 * 2 * 6 * 2 * 2  # every curve has all its episodes
    assert any("(16 of them stored from the same physics at another curve's 1.0)" in line for line in said)
    rows = stored(fresh)
    at = {
        p: {(j, m, i): (r, n) for j, m, point, i, r, n in rows if point == p}
        for p in ('{"gravity":1.0}', '{"force":1.0}')
    }
    assert len(at['{"gravity":1.0}']) == 2 * 2 * 2 * 2 and at['{"gravity":1.0}'] == at['{"force":1.0}']


@pytest.mark.parametrize(
    ("param", "says"),
    [
        ("gravity=0:1.5:11", "must be a finite positive number in [0.01, 10.0]"),
        ("gravity=-1,1", "must be a finite positive number"),
        ("gravity=1.5:0.5:3", "LO (1.5) must be below HI (0.5)"),
        ("gravity=0.5:1.5:1", "N must be between 2"),
        ("gravity", "write PARAM=LO:HI:N"),
        ("gravity=0.5:1.5", "LO:HI:N has three parts"),
        ("gravity=a,b", "could not convert"),
        ("gravity=nan,1", "finite positive number"),
        ("gravity=0.5,0.5", "listed twice"),
        ("friction=0.5:1.5:3", "no domain of the run has friction"),
    ],
)
def test_bad_ranges_are_exit_2_errors_naming_them(fresh, param, says):
    result = cli("sweep", str(fresh), "--param", param)
    assert result.returncode == 2 and says in result.stderr, result.stderr
    assert stored(fresh) == []


def test_other_bad_requests(fresh, tmp_path):
    grid = cli("sweep", str(fresh), "--param", "gravity=0.5,1", "--grid")
    assert grid.returncode == 2 and "--grid sweeps two parameters together; got 1" in grid.stderr
    assert cli("sweep", str(tmp_path), "--param", "gravity=0.5,1").returncode == 2  # not a run directory
    shutil.rmtree(fresh / "policies")
    none = cli("sweep", str(fresh), "--param", "gravity=0.5,1")
    assert none.returncode == 2 and "keep no policy to sweep" in none.stderr


def test_the_crossing_and_the_threshold_by_hand():
    factors = [0.5, 0.75, 1.0, 1.25, 1.5]
    means = [0.0, 60.0, 100.0, 80.0, 40.0]
    # below: from 1.0 (100) down to 0.75 (60), then 0.5 (0): 50 is crossed 10/60 of the way from 0.75 to 0.5
    assert breaking.crossing(factors, means, 50.0, "below") == pytest.approx(0.75 - 0.25 * 10 / 60)
    # above: 100 -> 80 -> 40: crossed 30/40 of the way from 1.25 to 1.5
    assert breaking.crossing(factors, means, 50.0, "above") == pytest.approx(1.25 + 0.25 * 30 / 40)
    assert breaking.crossing(factors, means, -1.0, "below") == -math.inf  # never below the line in the grid
    assert breaking.crossing([0.5, 1.5], [200.0, 10.0], 50.0, "above") == 1.5  # no point at 1.0: the first one below
    assert breaking.threshold(400.0, 0.5) == 200.0 and breaking.threshold(-10.0, 0.5) == -15.0


def test_the_breaking_point_and_its_interval_over_seeds_by_hand():
    factors = [0.5, 1.0, 1.5]
    # two seeds, nominal 100 each: seed 0 falls to 0 at 1.5, seed 1 stays at 100
    per_seed = np.array([[100.0, 100.0, 0.0], [100.0, 100.0, 100.0]])
    found = breaking.breaking_point(factors, per_seed, np.array([100.0, 100.0]))
    # the mean curve is 100, 100, 50 and the line 50: it reaches 50 at 1.5 but is not below it
    assert found["above"]["factor"] == math.inf and found["below"]["factor"] == -math.inf
    rng = np.random.default_rng(0)  # resamples of both seeds' index: {0, 0} breaks at 1.25, the others never
    idx = rng.integers(0, 2, size=(scoring.BOOTSTRAP_REPS, 2))
    breaks = np.where((idx == 0).all(axis=1), 1.25, math.inf)
    assert found["above"]["ci_low"] == np.quantile(breaks, 0.025, method="inverted_cdf") == 1.25
    assert found["above"]["ci_high"] == math.inf
    same = breaking.breaking_point(factors, np.array([[100.0, 100.0, 0.0]] * 3), np.array([100.0] * 3))
    assert same["above"] == {"factor": 1.25, "ci_low": 1.25, "ci_high": 1.25}


def test_the_breaking_point_resamples_the_shared_starts_by_hand():
    """One seed, two starts shared by every point: from start 0 the policy falls to 0 at 1.5, from start 1 it
    holds. Over seeds alone that is one certain curve (100, 100, 50: never below 50); resampling the starts
    finds the curve of start 0 alone, breaking at 1.25, in a quarter of the resamples."""
    factors = [0.5, 1.0, 1.5]
    per_seed = np.array([[[100.0, 100.0], [100.0, 100.0], [0.0, 100.0]]])  # [seeds, points, episodes]
    found = breaking.breaking_point(factors, per_seed, np.array([[100.0, 100.0, 100.0]]))  # [seeds, train draws]
    assert found["above"]["factor"] == math.inf
    starts = np.random.default_rng(0).integers(0, 2, size=(scoring.BOOTSTRAP_REPS, 2))  # the seed index is fixed
    breaks = np.where((starts == 0).all(axis=1), 1.25, math.inf)
    assert found["above"]["ci_low"] == np.quantile(breaks, 0.025, method="inverted_cdf") == 1.25
    seeds_only = breaking.breaking_point(factors, per_seed.mean(axis=2), np.array([100.0]))
    assert seeds_only["above"] == {"factor": math.inf, "ci_low": math.inf, "ci_high": math.inf}
    # returns that do not depend on the start: the two-way interval is the one over seeds, resample for resample
    alike = np.array([[[100.0] * 3, [100.0] * 3, [0.0] * 3], [[100.0] * 3] * 3])
    two_way = breaking.breaking_point(factors, alike, np.full((2, 4), 100.0))
    assert two_way == breaking.breaking_point(factors, alike.mean(axis=2), np.array([100.0, 100.0]))


def test_the_breaking_point_against_the_curves_own_nominal_point_is_paired_by_hand():
    """One seed, two starts: start 0 is hard at every factor (40 at nominal), start 1 easy (160). Against the
    curve's own 1.0 point the line moves with the starts: the policy loses 60% at 1.5 from either start, so
    every resample breaks, between 1.0 and 1.5. Against a nominal from other draws (100) it does not."""
    factors = [0.5, 1.0, 1.5]
    per_seed = np.array([[[40.0, 160.0], [40.0, 160.0], [16.0, 64.0]]])  # [seeds, points, episodes]
    paired = breaking.breaking_point(factors, per_seed, None, nominal_point=1)
    # mean curve 100, 100, 40 against a line of 50: (1.0, 100) to (1.5, 40) crosses 50 at 1.0 + 0.5 * 50 / 60
    assert paired["above"]["factor"] == pytest.approx(1.0 + 0.5 * 50 / 60)
    # each resample scales both the curve and its line by the same starts: every one crosses at the same factor
    assert paired["above"]["ci_low"] == pytest.approx(paired["above"]["ci_high"]) == paired["above"]["factor"]
    assert paired["below"] == {"factor": -math.inf, "ci_low": -math.inf, "ci_high": -math.inf}
    unpaired = breaking.breaking_point(factors, per_seed, np.array([[100.0] * 4]))
    assert unpaired["above"]["factor"] == pytest.approx(paired["above"]["factor"])  # the same point estimate,
    assert unpaired["above"]["ci_high"] == math.inf  # but all-easy resamples (64 > 50) never break
    with pytest.raises(ValueError, match="nominal"):
        breaking.breaking_point(factors, per_seed)


def test_a_curve_is_judged_against_its_own_nominal_point_else_the_train_split():
    def rows(factors):
        return [
            {"mode": "deterministic", "domain": "d", "agent": "a", "seed": s, "point": json.dumps({"force": f}),
             "idx": 0, "return": 100.0 if f >= 1.0 else 10.0}
            for s in (0, 1)
            for f in factors
        ]  # fmt: skip

    train = {("deterministic", "d", "a"): {0: {0: 400.0}, 1: {0: 400.0}}}
    own = breaking.curves(rows([0.5, 1.0, 1.5]), train)["deterministic"]["d"]["a"]["1d"]["force"]
    assert (own["nominal"], own["nominal_from"]) == (100.0, breaking.NOMINAL_FROM_SWEEP)
    assert own["breaking"]["below"]["factor"] == pytest.approx(1.0 - 0.5 * 50 / 90)  # 100 to 10: 50 at 0.72
    assert own["breaking"]["above"]["factor"] == math.inf
    other = breaking.curves(rows([0.5, 1.5]), train)["deterministic"]["d"]["a"]["1d"]["force"]
    assert (other["nominal"], other["nominal_from"]) == (400.0, breaking.NOMINAL_FROM_TRAIN)
    assert other["breaking"]["above"]["factor"] == 1.5  # 100 < 200: below the train split's line already
    assert "breaking" not in breaking.curves(rows([0.5, 1.5]), {})["deterministic"]["d"]["a"]["1d"]["force"]


def test_a_breaking_point_whose_line_is_under_the_floor_is_marked_and_footnoted(tmp_path):
    # an agent at 360 whose line (180) lies under what doing nothing scores (310) can sink to doing nothing
    # without crossing it: its "never breaks" must not read as robustness; one clearing the floor is unmarked
    def rows(agent, level):
        return [
            {"mode": "deterministic", "domain": "d", "agent": agent, "seed": s, "point": json.dumps({"force": f}),
             "idx": 0, "return": level * (0.86 if f != 1.0 else 1.0)}
            for s in (0, 1)
            for f in (0.5, 1.0, 1.5)
        ]  # fmt: skip

    floor = {"zero": 310.0, "random": 247.0}
    found = breaking.curves(rows("stuck", 360.0) + rows("able", 900.0), {}, floors={"d": floor})
    stuck, able = (found["deterministic"]["d"][a]["1d"]["force"] for a in ("stuck", "able"))
    assert stuck["under_floor"] == floor and "under_floor" not in able
    assert stuck["breaking"]["below"]["factor"] == -math.inf  # 0.86 of 360 = 310: still above its own line
    text = "\n".join(sweep_report.markdown(found))
    assert "| stuck | force | 360.0 | < 0.5 [< 0.5, < 0.5] ‡ | > 1.5 [> 1.5, > 1.5] ‡ |" in text
    assert "| able | force | 900.0 | < 0.5 [< 0.5, < 0.5] | > 1.5 [> 1.5, > 1.5] |" in text
    assert "‡ the line (0.5 of the nominal return) is at or under the floor, the better of doing nothing (310)" in text
    assert "‡" not in "\n".join(
        sweep_report.markdown(breaking.curves(rows("stuck", 360.0), {}))
    )  # no floor known: no mark
    assert breaking.under_floor(620.0, 0.5, floor) is True and breaking.under_floor(621.0, 0.5, floor) is False
    legends = []

    def save(fig, ax, path):
        legends.append(ax.get_legend_handles_labels()[1])
        fig.clf()
        return path

    sweep_report.figures(found, tmp_path, save)  # the figure draws the floor it is read against
    assert legends == [["able", "stuck", "floor: a trivial policy (‡)"]]
    page = pages._sweep_svg("d", "force", {"stuck": stuck, "able": able})  # the board's web page draws it too
    assert page.count("floor: a trivial policy (310) ‡") == 1 and page.count("<polyline") == 2
    assert "floor" not in pages._sweep_svg("d", "force", {"able": able})  # no line under it: not drawn
    # what each keeps, paired against the reference: the stuck agent's 0.86 is marked, the able one's is not
    paired = breaking.curves(rows("stuck", 360.0) + rows("able", 900.0), {}, reference="able", floors={"d": floor})
    kept = "\n".join(sweep_report.kept_table("d", paired["deterministic"]["d"], ["force"]))
    assert "| force | 0.5 | 0.86 [0.86, 0.86] | 0.86 [0.86, 0.86] ‡ | +0.00 [+0.00, +0.00] |" in kept
    assert "‡ that agent's breaking line is under the floor" in kept


def test_what_a_policy_keeps_is_a_ratio_of_means_on_its_own_resamples_by_hand():
    """Seed 0 goes 100 to 50 at 0.5, seed 1 (its nominal 300) to 0: kept is (50 + 0) / (100 + 300), not the
    mean of the seeds' ratios (0.25). A policy that loses exactly half from every seed and start keeps 0.5 in
    every resample: numerator and denominator are resampled together."""
    grid = np.array([[[50.0], [100.0], [100.0]], [[0.0], [300.0], [300.0]]])  # [seeds, points, episodes]
    ((value, low, high),) = breaking.kept([grid], 1)
    assert value.tolist() == [0.125, 1.0, 1.0]
    assert low[0] < 0.125 < high[0] and low[1] == high[1] == 1.0
    levels = np.array([[[40.0, 160.0]], [[90.0, 10.0]], [[300.0, 70.0]]])  # three seeds, two starts, at 1.0
    half = np.concatenate([levels * 0.5, levels], axis=1)
    ((value, low, high),) = breaking.kept([half], 1)
    assert value[0] == low[0] == high[0] == 0.5


def test_the_difference_of_two_agents_retention_is_paired_by_seed_and_start_by_hand():
    """Both agents keep 20% from seed 0 and all of it from seed 1: each one's retention is uncertain (which
    seeds a resample draws), their difference is not (the same seeds for both, every resample 0)."""
    rows = [
        {"mode": "deterministic", "domain": "d", "agent": agent, "seed": s, "point": json.dumps({"force": f}),
         "idx": i, "return": (100.0 + 10 * i) * (0.2 if s == 0 and f == 0.5 else 1.0)}
        for agent in ("ref", "other")
        for s in (0, 1)
        for i in (0, 1)
        for f in (0.5, 1.0)
    ]  # fmt: skip
    found = breaking.curves(rows, {}, reference="ref")["deterministic"]["d"]
    other, ref = found["other"]["1d"]["force"]["points"][0], found["ref"]["1d"]["force"]["points"][0]
    assert other["kept"] == ref["kept"] == pytest.approx(0.6)  # (0.2 + 1) / 2 of equal nominals
    assert other["kept_ci_low"] < 0.6 < other["kept_ci_high"]  # seeds drawn both 0 or both 1 in some resamples
    assert other["versus"] == {"agent": "ref", "difference": 0.0, "ci_low": 0.0, "ci_high": 0.0, "n_seeds": 2,
                               "episodes": 2}  # fmt: skip
    assert "versus" not in ref
    # without a reference no pairing is made; the retention is still there
    assert "versus" not in breaking.curves(rows, {})["deterministic"]["d"]["other"]["1d"]["force"]["points"][0]


def test_a_killed_sweep_whose_points_share_no_seed_is_scored_point_by_point():
    """Points evaluated for disjoint seeds (a sweep stopped part way): each point over its own seeds, and no
    breaking point, since no seed's curve is whole; the report does not fail on it."""
    rows = [
        {"mode": "deterministic", "domain": "d", "agent": "a", "seed": s, "point": json.dumps({"force": f}),
         "idx": 0, "return": 10.0 * s}
        for f, seeds in ((0.5, (0, 1)), (1.0, (2, 3)))
        for s in seeds
    ]  # fmt: skip
    curve = breaking.curves(rows, {})["deterministic"]["d"]["a"]["1d"]["force"]
    assert [(p["factor"], p["mean"], p["n_seeds"]) for p in curve["points"]] == [(0.5, 5.0, 2), (1.0, 25.0, 2)]
    assert "breaking" not in curve


def test_a_curves_band_covers_the_starts_every_seed_shares():
    """Two seeds alike, from two starts: one start fails (0), one holds (100). Over seeds the band is a point;
    over seeds and starts it spans both."""
    rows = [
        {"mode": "deterministic", "domain": "d", "agent": "a", "seed": s, "point": '{"gravity":1.0}', "idx": i,
         "return": 100.0 * i}
        for s in (0, 1)
        for i in (0, 1)
    ]  # fmt: skip
    (point,) = breaking.curves(rows, {})["deterministic"]["d"]["a"]["1d"]["gravity"]["points"]
    assert point["mean"] == 50.0 and point["ci_low"] == 0.0 and point["ci_high"] == 100.0


def test_trace_worst_opens_the_lowest_episodes_traced_on_demand_from_the_stored_draw(fresh):
    from bench.results import report
    from bench.worker import traces

    result = cli("trace", str(fresh), "--worst", "3", "--split", "extreme", "--mode", "stochastic")
    assert result.returncode == 0, result.stderr
    assert "traced now" in result.stdout and "not the stored" not in result.stdout  # the re-run gave each return
    episodes = sorted(
        (e for e in report.load(fresh)["episodes"]["stochastic"] if e["split"] == "extreme"), key=lambda e: e["return"]
    )[:3]
    for e in episodes:
        path = fresh / "traces" / f"{e['job_id']}-extreme-stochastic-{e['idx']}.rrd"
        data = traces.read(path)  # a real recording, read back
        total = sum(v["Scalars:scalars"][0] for v in data["/episode/0/reward"]["steps"].values())
        assert total == pytest.approx(e["return"], abs=1e-6)
        for name, factor in e["params"].items():
            assert data[f"/episode/0/params/{name}"]["static"]["Scalars:scalars"] == pytest.approx(
                np.atleast_1d(factor)
            )
    assert cli("trace", str(fresh)).returncode == 0  # the listing names them by split, mode and draw
    listed = {t["file"]: t for t in report.trace_listing(fresh)}
    e = episodes[0]
    shown = listed[f"traces/{e['job_id']}-extreme-stochastic-{e['idx']}.rrd"]
    assert (shown["job_id"], shown["split"]) == (e["job_id"], f"extreme (stochastic #{e['idx']})")
    nothing = cli("trace", str(fresh), "--worst", "2", "--split", "wide")
    assert nothing.returncode == 2 and "the run's splits: extreme, random, train" in nothing.stderr


def test_an_entry_carries_its_runs_sweeps_and_its_board_shows_the_curves(fresh, tmp_path, monkeypatch):
    assert cli("sweep", str(fresh), "--param", "gravity=0.5:1.5:3", "--episodes", "2").returncode == 0
    boards = tmp_path / "boards"
    for agent in ("sac", "clac"):
        done = cli("submit", str(fresh), "--name", agent, "--agent", agent, "--boards", str(boards))
        assert done.returncode == 0, done.stderr
    path = boards / "smoke" / "sac.json"
    entry = json.loads(path.read_text())
    returns = entry["sweeps"]["stochastic"]["pybullet/double_pendulum"]['{"gravity":0.5}']
    assert set(returns) == {"0", "1"} and all(len(v) == 2 for v in returns.values())
    made = submission.materialise(path, tmp_path / "made")  # an entry's own sweeps come with it
    assert {r[:4] for r in stored(made)} == {r[:4] for r in stored(fresh) if "pybullet-double-pendulum-sac" in r[0]}
    again = cli("sweep", str(path), "--param", "gravity=0.5:1.5:3", "--episodes", "2", "--out", str(tmp_path / "made"))
    assert again.returncode == 0 and "every one of its episodes is already stored" in again.stderr
    full = cli("leaderboard", "verify", "smoke", "--full", "--boards", str(boards))
    assert full.returncode == 0, full.stderr  # every sweep episode re-run from the entry's policies, too
    # 48 protocol episodes (2 seeds x 2 domains x 3 splits x 2 draws x 2 modes) + 24 of the sweep (x 3 points)
    assert "sac: 72 episodes re-run from its policies gave the stored returns" in full.stderr
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    readme = (boards / "smoke" / "README.md").read_text()
    assert "Sweeps (`bench sweep`)" in readme and "| sac | gravity | 0.5 to 1.5 |" in readme
    page = (boards / "smoke" / "index.html").read_text()
    assert "pybullet/double_pendulum: sweep over gravity" in page and page.count("<polyline") == 2
    assert "kept at the ends" not in readme  # the paired retention is a paper board's (its agents against CLAC)

    # smoke standing in for a paper suite: the board pairs the entries' retention against CLAC's, seed by seed and
    # start by start, and gets the run's own numbers (report.md's table, from the same episodes)
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    readme = (boards / "smoke" / "README.md").read_text()
    title = "### pybullet/double_pendulum: kept at the ends of each range, paired against clac"
    assert f"{title} (entries clac (clac), sac (sac); population, fp32)" in readme
    deterministic = (fresh / "report.md").read_text().split("## Sweeps (stochastic evaluation)")[0]
    run_rows = [line for line in deterministic.split(title)[1].splitlines() if line.startswith("| gravity |")]
    board_rows = [line for line in readme.split(title)[1].splitlines() if line.startswith("| gravity |")]
    assert len(run_rows) == 2 and board_rows == run_rows  # factors 0.5 and 1.5: clac, sac, sac - clac
    page = (boards / "smoke" / "index.html").read_text()
    assert f"{title[4:]} (entries clac (clac), sac (sac); population, fp32)</h3>" in page

    forged = json.loads(json.dumps(entry))
    forged["sweeps"]["deterministic"]["pybullet/double_pendulum"]['{"gravity":1.5}']["1"][0] += 25.0
    path.write_text(json.dumps(forged))
    caught = cli("leaderboard", "verify", "smoke", "--full", "--boards", str(boards))
    assert caught.returncode == 1 and "1 re-run sweep episodes do not give the stored returns" in caught.stderr

    entry["sweeps"]["deterministic"]["pybullet/double_pendulum"]['{"friction":0.5}'] = returns
    path.write_text(json.dumps(entry))
    bad = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert (
        bad.returncode == 1
        and """'{"friction":0.5}' is not a point of pybullet/double_pendulum's factors""" in bad.stderr
    )


def test_a_board_entry_is_swept_without_its_run_and_gives_the_runs_numbers(fresh, tmp_path):
    boards = tmp_path / "boards"
    assert cli("submit", str(fresh), "--name", "clac", "--agent", "clac", "--boards", str(boards)).returncode == 0
    entry_file = boards / "smoke" / "clac.json"
    made = cli("sweep", str(entry_file), "--param", "force=0.7,1.3", "--episodes", "2", "--out", str(tmp_path / "runs"))
    assert made.returncode == 0, made.stderr
    (entry_run,) = (tmp_path / "runs").iterdir()
    assert entry_run.name.startswith("smoke-") and entry_run.name.endswith("-entry-clac")
    assert cli("sweep", str(fresh), "--param", "force=0.7,1.3", "--episodes", "2").returncode == 0
    mine = {(r[0], r[1], r[2], r[3]): r[4] for r in stored(fresh) if "-clac-" in r[0]}
    theirs = {(r[0], r[1], r[2], r[3]): r[4] for r in stored(entry_run)}
    assert theirs and theirs == {k: v for k, v in mine.items() if k in theirs}  # the same returns, bit for bit
    assert len(theirs) == len([k for k in mine if "pybullet" in k[0]])
    scores = json.loads(cli("report", str(entry_run), "--json").stdout)["scores"]
    original = json.loads(cli("report", str(fresh), "--json").stdout)["scores"]
    for mode in ("deterministic", "stochastic"):
        for domain in ("nchain", "pybullet/double_pendulum"):
            for split, cell in original[mode][domain]["clac"].items():
                assert scores[mode][domain]["clac"][split] == pytest.approx(cell)
    unverified = tmp_path / "unverified.json"
    data = json.loads(entry_file.read_text())
    data.pop("policies")
    data["unverified_reason"] = "kept none"
    unverified.write_text(json.dumps(data))
    refused = cli("sweep", str(unverified), "--param", "force=0.7,1.3", "--out", str(tmp_path / "x"))
    assert refused.returncode == 2 and "only an entry with its policies can be swept" in refused.stderr


def test_a_heatmap_cell_is_centred_on_its_grid_point():
    assert sweep_report._edges([0.5, 0.75, 1.0]).tolist() == [0.375, 0.625, 0.875, 1.125]
    assert sweep_report._edges([0.5, 1.0, 2.0]).tolist() == [0.25, 0.75, 1.5, 2.5]  # uneven: midway between neighbours


def test_json_output_writes_nan_and_infinities_as_null():
    from bench.cli import strict_json as dumps

    value = {
        "breaking": {"below": {"factor": -math.inf, "ci_low": np.float64("-inf"), "ci_high": 0.62}},
        "points": [{"kept": math.nan, "n_seeds": 3}, {"kept": 1.0, "n_seeds": 3}],
        "range": (0.5, math.inf),
    }
    assert strict_json(dumps(value)) == {
        "breaking": {"below": {"factor": None, "ci_low": None, "ci_high": 0.62}},
        "points": [{"kept": None, "n_seeds": 3}, {"kept": 1.0, "n_seeds": 3}],
        "range": [0.5, None],
    }


def test_a_board_shows_an_entrys_2d_sweep_as_the_reports_table(fresh, tmp_path):
    """A 2-D grid an entry carries is drawn on both pages as report.md has it: its mean returns, the cells under the
    breaking line marked."""
    grid = ["--param", "gravity=0.9,1.0", "--param", "pole2_mass=1.0,1.1", "--grid", "--episodes", "1"]
    assert cli("sweep", str(fresh), *grid).returncode == 0
    boards = tmp_path / "boards"
    done = cli("submit", str(fresh), "--name", "sac", "--agent", "sac", "--boards", str(boards))
    assert done.returncode == 0, done.stderr
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    report = (fresh / "report.md").read_text().split("## Sweeps (stochastic evaluation)")[0]
    title = "### pybullet/double_pendulum / sac: gravity x pole2_mass"
    table = [line for line in report.split(title)[1].split("\n\n")[1].splitlines() if line.startswith("|")]
    assert len(table) == 4  # header, rule, pole2_mass 1.0 and 1.1
    readme = (boards / "smoke" / "README.md").read_text()
    assert title in readme and all(line in readme for line in table)
    page = (boards / "smoke" / "index.html").read_text()
    assert "<h3>pybullet/double_pendulum / sac: gravity x pole2_mass" in page
    first_value = table[2].split("|")[2].strip()  # gravity 0.9, pole2_mass 1.0
    assert f"<td>{first_value}</td>" in page


def test_a_heat_maps_values_are_dark_on_its_bright_cells_and_light_on_its_dark_ones(tmp_path):
    """viridis runs from dark purple to bright yellow: white text is unreadable on the bright end."""
    import matplotlib

    matplotlib.use("Agg")
    points = [
        {"factors": {"gravity": g, "force": f}, "mean": mean}
        for (g, f), mean in zip(
            [(0.9, 0.9), (1.1, 0.9), (0.9, 1.1), (1.1, 1.1)], [0.0, 100.0, 900.0, 1000.0], strict=True
        )
    ]
    found = {
        "deterministic": {
            "pybullet/double_pendulum": {
                "sac": {"2d": {"gravity,force": {"params": ["gravity", "force"], "points": points}}}
            }
        }
    }
    colours = {}

    def save(fig, ax, path):
        colours.update({text.get_text(): text.get_color() for text in ax.texts})
        return path

    sweep_report.figures(found, tmp_path, save)
    assert colours == {"0": "white", "100": "white", "900": "black", "1000": "black"}
