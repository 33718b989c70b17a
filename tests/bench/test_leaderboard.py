"""Leaderboards: submit, refuse, verify (a hand-edited score is caught), render, sort in a real browser."""

import html as html_lib
import json
import os
import random
import re
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from algos import policy as policy_data
from bench.boards import checks, extensions, pages, schema, tables, verification
from bench.plan.suite import load_suite, resolve
from bench.results import claims
from bench.worker import policies
from tests.bench.inprocess import cli

pytestmark = pytest.mark.slow  # trains, runs `bench` or builds a wheel: not in the fast loop (`-m "not slow"`)

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]
SMOKE = resolve(load_suite("smoke"))


def bench(*args):
    return subprocess.run([*BENCH, *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def run_dir(shared_run, tmp_path_factory):
    """A finished smoke run with the example outside agent beside CLAC and SAC (this module's copy of it)."""

    def build(out):
        tmp = tmp_path_factory.mktemp("tmpdir")
        args = ["run", "--suite", "smoke", "--agents", "clac,sac,examples.td3_agent:make_agent", "--out", str(out)]
        result = subprocess.run(
            [*BENCH, *args], capture_output=True, text=True, timeout=600, env={**os.environ, "TMPDIR": str(tmp)}
        )
        assert result.returncode == 0, result.stderr
        assert list(tmp.glob("SB3-*")) == []  # the plug-in's SB3 logger, left alone, makes a folder per learn()
        assert re.search(r"nchain-\S*td3\S*-s1: checkpoint 2/2 at step 200, ", result.stderr)  # a per-job unit's log
        (path,) = out.iterdir()
        return path

    return shared_run("smoke-with-td3", build)


@pytest.fixture(scope="module")
def submitted(tmp_path_factory, run_dir):
    root = tmp_path_factory.mktemp("submitted") / "leaderboards"
    for name, agent in (("clac", "clac"), ("sac", "sac"), ("td3-example", "examples.td3_agent:make_agent")):
        result = cli(
            "submit", str(run_dir), "--name", name, "--agent", agent, "--boards", str(root), "--machine", "test machine"
        )
        assert result.returncode == 0, result.stderr
    return root


@pytest.fixture
def boards(tmp_path, submitted):
    """A fresh copy of the three submitted entries for each test to change."""
    return shutil.copytree(submitted, tmp_path / "leaderboards")


def test_the_report_says_a_deterministic_agents_stochastic_scores_repeat_its_deterministic_ones(run_dir):
    """TD3 samples nothing: its stochastic episodes equal its deterministic ones, and the report says so,
    only of it (CLAC and SAC sample from their policies)."""
    from bench.results import report, scoring

    same = scoring.acts_deterministically(report.load(run_dir)["episodes"])
    assert same == {d: ["examples.td3_agent:make_agent"] for d in ("nchain", "pybullet/double_pendulum")}
    stochastic = (run_dir / "report.md").read_text().split("## Scores, stochastic evaluation")[1]
    note = "examples.td3_agent:make_agent: the stochastic episodes are the deterministic ones, episode for episode"
    assert stochastic.count(note) == 2


def test_submitted_entries_verify(boards):
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 0, result.stderr
    assert "3 entries verified" in result.stderr
    for i, name in enumerate(("clac", "sac", "td3-example"), 1):  # a line as each re-run starts: its progress
        assert f"re-running {name} from its policies ({i} of 3;" in result.stderr
    entry = json.loads((boards / "smoke" / "td3-example.json").read_text())
    assert entry["agent"] == {"name": "examples.td3_agent:make_agent", "source": "import-path", "config": {}}
    assert entry["machine"] == "test machine" and entry["budget"] == {"nchain": 200, "pybullet/double_pendulum": 200}
    assert entry["schema_version"] == 3
    assert list(entry["per_seed"]) == list(entry["scores"]) == ["deterministic", "stochastic"]  # the mode level
    assert set(entry["per_seed"]["deterministic"]["nchain"]) == {"train", "random", "extreme"}
    assert set(entry["per_seed"]["deterministic"]["nchain"]["extreme"]) == {"0", "1"}
    assert (entry["trainer"], entry["precision"]) == ("sb3", "fp32")  # a plug-in trains per job
    clac = json.loads((boards / "smoke" / "clac.json").read_text())
    assert (clac["trainer"], clac["precision"]) == ("population", "fp32")  # the built-ins' default


def test_a_hand_edited_score_fails_verify_naming_the_entry(boards):
    path = boards / "smoke" / "sac.json"
    entry = json.loads(path.read_text())
    entry["per_seed"]["deterministic"]["pybullet/double_pendulum"]["extreme"]["1"] += 50.0
    path.write_text(json.dumps(entry))
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1
    assert "entry 'sac' does not hold" in result.stderr
    assert "pybullet/double_pendulum/extreme/mean" in result.stderr
    assert "'clac'" not in result.stderr


def test_an_edited_summary_and_a_broken_schema_fail_verify(boards):
    clac = boards / "smoke" / "clac.json"
    entry = json.loads(clac.read_text())
    entry["scores"]["deterministic"]["nchain"]["train"]["iqm"] = 0.0
    clac.write_text(json.dumps(entry))
    td3 = boards / "smoke" / "td3-example.json"
    entry = json.loads(td3.read_text())
    entry["code"] = "import os"  # entries are data only: unknown fields are refused
    td3.write_text(json.dumps(entry))
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1
    assert "entry 'clac' does not hold" in result.stderr and "nchain/train/iqm: stored 0.0" in result.stderr
    assert "entry 'td3-example' does not hold" in result.stderr and "schema: code" in result.stderr


def refused(args, says):
    result = cli(*args)
    assert result.returncode == 2, result.stderr
    assert says in result.stderr, result.stderr


def test_refusals(boards, run_dir, tmp_path):
    root = ["--boards", str(boards)]
    refused(["submit", str(run_dir), "--name", "clac", "--agent", "clac", *root], "already on the 'smoke' board")
    refused(["submit", str(run_dir), "--name", "x", *root], "choose one with --agent")
    refused(["submit", str(run_dir), "--name", "Bad Name!", "--agent", "clac", *root], "must be lowercase")
    assert cli("submit", str(run_dir), "--name", "clac", "--agent", "clac", "--replace", *root).returncode == 0

    unfinished = tmp_path / "unfinished"
    shutil.copytree(run_dir, unfinished, ignore=shutil.ignore_patterns("checkpoints"))
    with sqlite3.connect(unfinished / "results.sqlite") as db:
        db.execute("UPDATE jobs SET status = 'pending' WHERE job_id = 'nchain-clac-s1'")
    refused(["submit", str(unfinished), "--name", "y", "--agent", "clac", *root], "the run is unfinished")

    scaled = bench(
        "run",
        "--suite",
        "smoke",
        "--agents",
        "sac",
        "--domains",
        "nchain",
        "--scale",
        "0.5",
        "--out",
        str(tmp_path / "scaled"),
    )
    assert scaled.returncode == 0, scaled.stderr
    (scaled_dir,) = (tmp_path / "scaled").iterdir()
    refused(["submit", str(scaled_dir), "--name", "z", *root], "the run is scaled")

    few = bench("run", "--suite", "smoke", "--agents", "sac", "--seeds", "1", "--out", str(tmp_path / "few"))
    assert few.returncode == 0, few.stderr
    (few_dir,) = (tmp_path / "few").iterdir()
    refused(["submit", str(few_dir), "--name", "z", *root], "the run has 1 seeds; the 'smoke' suite requires 2")

    changed = tmp_path / "smoke.toml"  # the official name with another protocol (3 draws on the N-chain, not 2)
    changed.write_text(
        (Path(__file__).resolve().parents[2] / "bench" / "suites" / "smoke.toml")
        .read_text()
        .replace("eval_episodes = 2\nblocks = 2", "eval_episodes = 3\nblocks = 2")
    )
    other = bench(
        "run", "--suite", str(changed), "--agents", "sac", "--domains", "nchain", "--out", str(tmp_path / "o")
    )
    assert other.returncode == 0, other.stderr
    (other_dir,) = (tmp_path / "o").iterdir()
    refused(["submit", str(other_dir), "--name", "z", *root], "is not the official 'smoke' suite")


def test_a_run_of_some_of_the_suites_domains_is_an_entry_for_those(tmp_path):
    """The official protocol for the domains it ran; the board shows the others as not run."""
    out, root = tmp_path / "runs", tmp_path / "boards"
    result = bench("run", "--suite", "smoke", "--agents", "sac", "--domains", "nchain", "--out", str(out))
    assert result.returncode == 0, result.stderr
    (run,) = out.iterdir()
    assert cli("submit", str(run), "--name", "sac-chain", "--boards", str(root)).returncode == 0
    verified = cli("leaderboard", "verify", "smoke", "--boards", str(root))
    assert verified.returncode == 0, verified.stderr
    assert cli("leaderboard", "show", "smoke", "--boards", str(root)).returncode == 0
    readme = (root / "smoke" / "README.md").read_text()
    assert "## nchain" in readme and "sac-chain" in readme.split("## pybullet/double_pendulum")[0]
    assert "## pybullet/double_pendulum\n\nNot run: no entry has results for this domain" in readme
    entry = json.loads((root / "smoke" / "sac-chain.json").read_text())
    entry["budget"]["nchain"] = 100  # the domain it has must still follow the protocol
    (root / "smoke" / "sac-chain.json").write_text(json.dumps(entry))
    broken = cli("leaderboard", "verify", "smoke", "--boards", str(root))
    assert broken.returncode == 1 and "nchain: budget 100 steps, the suite's is 200" in broken.stderr


def test_a_paper_suites_board_shows_the_claims_from_its_entries(boards, monkeypatch):
    """On the boards of the paper suites the three claims are computed from the CLAC / SAC / MIRL entries
    (smoke stands in for a paper suite here: a real one takes hours to run)."""
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    entry = json.loads((boards / "smoke" / "clac.json").read_text())
    assert set(entry["training"]) == {"nchain", "pybullet/double_pendulum"}
    assert set(entry["training"]["nchain"]) == {"steps_to_within_5pct", "final_block_reward_per_step"}
    assert set(entry["training"]["pybullet/double_pendulum"]["training_area"]) == {"0", "1"}
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    readme = (boards / "smoke" / "README.md").read_text()
    assert (
        "## The paper's claims, computed as the paper states them (entries clac (clac), sac (sac); population" in readme
    )
    for claim in (
        "Claim 1, nchain (training curves)",
        "Claim 2, pybullet/double_pendulum (deterministic evaluation)",
        "Claim 2, pybullet/double_pendulum (stochastic evaluation)",
        "Claim 3, pybullet/double_pendulum (training curves)",
    ):
        assert f"**{claim}: " in readme, claim
    page = (boards / "smoke" / "index.html").read_text()
    assert "Claim 2, pybullet/double_pendulum (stochastic)" in page
    # the entries carry their episodes: claim 2's intervals resample the draws too, and say so; none marked †
    assert claims.INTERVAL_NOTE in readme and claims.INTERVAL_NOTE in page and "] † |" not in readme


def test_show_ranks_and_writes_markdown_and_html(boards):
    result = cli("leaderboard", "show", "smoke", "--boards", str(boards))
    assert result.returncode == 0, result.stderr
    assert "ranked by extreme.iqm" in result.stdout
    readme = (boards / "smoke" / "README.md").read_text()
    assert "## nchain" in readme and "td3-example" in readme
    entries, _ = checks.read_board(boards, "smoke")
    ranked = [n for n, _ in tables.ranking(entries, "pybullet/double_pendulum", "extreme.iqm")]
    iqms = [entries[n].cells("deterministic")["pybullet/double_pendulum"]["extreme"].iqm for n in ranked]
    assert iqms == sorted(iqms, reverse=True)
    gaps = [n for n, _ in tables.ranking(entries, "nchain", "random.gap")]
    values = [entries[n].cells("deterministic")["nchain"]["random"].gap for n in gaps]
    assert values == sorted(values)
    html = (boards / "smoke" / "index.html").read_text()
    assert "http" not in html.replace("http://www.w3.org/2000/svg", "")  # self-contained: nothing fetched
    assert html.count("<svg") == 2
    # the floor under each robot domain's ranking, in both formats, from what trivial policies score there
    floor = tables.floor_line(
        claims.floors(schema.official_resolved("smoke"), ["pybullet/double_pendulum"])["pybullet/double_pendulum"]
    )
    assert floor.startswith("Floor: doing nothing (") and "uniform random actions (" in floor
    pendulum, chain = readme.split("## pybullet/double_pendulum")[1], readme.split("## nchain")[1].split("## ")[0]
    assert floor in pendulum.split("## ")[0] and "Floor:" not in chain  # the N-chain has no trivial-policy floor
    assert tables.md(floor) in readme and html_lib.escape(floor) in html
    assert cli("leaderboard", "show", "smoke", "--by", "extreme.median", "--boards", str(boards)).returncode == 2


def test_the_page_sorts_in_headless_chromium(boards):
    webdriver = pytest.importorskip("selenium.webdriver")
    if shutil.which("chromium") is None or shutil.which("chromedriver") is None:
        pytest.skip(
            "Debian's chromium and chromium-driver are not installed: as root, `apt-get install chromium "
            "chromium-driver` (what .ci/run does when it runs as root), then rerun this test"
        )
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
    ):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    try:
        driver.get((boards / "smoke" / "index.html").as_uri())
        table = driver.find_element(By.ID, "board-pybullet/double_pendulum")
        rows = table.find_elements(By.CSS_SELECTOR, "tbody tr")
        assert len(rows) == 3

        def column(k):
            return [
                r.find_elements(By.TAG_NAME, "td")[k].text for r in table.find_elements(By.CSS_SELECTOR, "tbody tr")
            ]

        headers = table.find_elements(By.TAG_NAME, "th")
        headers[1].click()  # entry name, ascending
        assert column(1) == sorted(column(1))
        headers[1].click()  # and descending
        assert column(1) == sorted(column(1), reverse=True)
        train = [h.text for h in headers].index("train iqm")
        headers[train].click()
        values = [float(v.split()[0]) for v in column(train)]  # "253.12 [213.5, 292.7]": the IQM, its CI
        assert values == sorted(values)
    finally:
        driver.quit()


def test_a_rerun_that_reorders_a_near_tie_does_not_leave_an_entry_out():
    """Seen on an AVX2 machine: one episode of mirl-pybullet-fp32 (made on AVX512) re-ran 1.33 higher (9,356.67
    against 9,355.35: rounding, within the board's print tolerance of 0.94 on the per-seed means it moves), and
    its train gap then sorted past that of sac-pybullet-fp32-paired, a protocol-2 entry the board never ranks
    it against, so ``show`` left it out. The orders ``verify`` compares are within each protocol version, and
    entries whose values lie within the print tolerance are a tie; the same change, larger, still counts. The
    board here is the PyBullet entries of cross-sim, both protocols (the other engines' entries are other tables:
    rendering them too only takes time), printed from the stored entries once for both changes."""
    root = Path(__file__).resolve().parents[2] / "leaderboards"
    read, unreadable = checks.read_board(root, "cross-sim")
    held, problems = verification.checked_entries("cross-sim", schema.official_resolved("cross-sim"), read, unreadable)
    assert problems == {}
    held = {n: e for n, e in held.items() if "-pybullet-" in n}  # and, since 2026-12-24, protocol 2's extra seeds
    assert len(held) == 9 and {schema.entry_version(e) for e in held.values()} == {1, 2}

    def change(value):
        return verification.Changed(
            "episodes", "deterministic", "pybullet/double_pendulum", "train", 3, 1, value, 9355.345627608662
        )

    pages: dict = {}
    near = verification._printed_change("cross-sim", held, "mirl-pybullet-fp32", [change(9356.671731822342)], pages)
    assert near == "" and len(pages) == 1
    assert "would read" in verification._printed_change(
        "cross-sim", held, "mirl-pybullet-fp32", [change(12000.0)], pages
    )


def test_the_committed_boards_verify():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "leaderboards"
    result = cli("leaderboard", "verify", "quick", "--boards", str(root))
    assert result.returncode == 0, result.stderr
    for name in ("clac", "mirl", "sac"):  # the shipped quick entries carry policies and re-run to their numbers
        assert f"{name}: 72 episodes re-run from its policies gave the stored returns" in result.stderr
    entries, _ = checks.read_board(root, "quick")
    assert sorted(entries) == ["clac", "mirl", "sac"]
    assert all(schema.carries_policies(e) for e in entries.values())
    assert all(e.overrides["scale"] == 1.0 for e in entries.values())
    assert all((e.trainer, e.precision) == ("population", "fp32") for e in entries.values())  # the default trainer
    # the pendulum at the paper's budget (20 seeds x 50K steps): bf16 entries made before entries carried
    # policies (their run is gone) beside the fp32 replication's. Every entry passes the data checks (each
    # number recomputed from its episodes, the policies' digest); one entry's policies are re-run here, one
    # draw per split (a 1,000-step episode each: CI time), which catches a change in evaluation that would
    # break the committed numbers. `bench leaderboard verify paper` re-runs all three (docs/results.md).
    read, unreadable = checks.read_board(root, "paper")
    paper, problems = verification.checked_entries("paper", schema.official_resolved("paper"), read, unreadable)
    # and, since 2026-12-23, the fp32 entries' policies re-evaluated under protocol 2 (paired draws, 500 per split)
    paired = ["clac-fp32-paired", "mirl-fp32-paired", "sac-fp32-paired"]
    # and, since 2026-12-24, the plan's extra seeds (20-59) of each, submitted as extensions of those entries
    more = [f"{a}-fp32-paired-s20-59" for a in ("clac", "mirl", "sac")]
    assert problems == {} and sorted(paper) == sorted(
        ["clac", "clac-fp32", "mirl", "mirl-fp32", "sac", "sac-fp32", *paired, *more]
    )
    again = verification.rerun(root / "paper", paper["clac-fp32"], 1, random.Random(0))
    assert again.problems == [] and again.episodes >= 20 * 3 * 2  # every seed, split and mode
    for name, entry in paper.items():
        assert entry.budget == {"pybullet/double_pendulum": 50_000} and entry.overrides["scale"] == 1.0
        fp32 = "-fp32" in name
        assert (entry.trainer, entry.precision) == ("population", "fp32" if fp32 else "bf16")
        assert schema.carries_policies(entry) == fp32 and entry.schema_version == (3 if fp32 else 1)
        assert sorted(entry.per_seed) == ["deterministic", "stochastic"]  # schema 1 read into the mode level
        for per_seed in (entry.seeds("deterministic"), entry.seeds("stochastic")):
            n = 40 if name.endswith("-s20-59") else 20
            assert {split: len(seeds) for split, seeds in per_seed["pybullet/double_pendulum"].items()} == {
                "train": n,
                "random": n,
                "extreme": n,
            }
    assert set(paper["clac-fp32"].sweeps["deterministic"]["pybullet/double_pendulum"]) >= {
        json.dumps({p: 0.5}, separators=(",", ":")) for p in ("force", "gravity", "pole1_mass", "pole2_mass")
    }
    readme = (root / "paper" / "README.md").read_text()
    assert readme.count("Not run: no entry has results") == 2  # the N-chain and Ant
    assert "## Unverified entries" in readme and readme.count("| on trust; protocol 1 (each split's own draws) |") == 3
    # the bf16 entries ranked apart from the verified ones; each entry with its extension as one (60 seeds)
    shown = extensions.pooled(paper)
    view = tables.board("paper", shown, "extreme.iqm")
    pendulum = "pybullet/double_pendulum"
    assert [(r.rank, r.name) for r in view.trusted[pendulum]] == [(1, "sac"), (2, "clac"), (3, "mirl")]
    assert all(schema.carries_policies(shown[r.name]) for r in view.tables[pendulum])
    assert [r.rank for r in view.tables[pendulum]] == [1, 2, 3, 1, 2, 3]  # protocol 2's, then protocol 1's
    assert [r.name for r in view.tables[pendulum]][:3] == [
        f"{a}-fp32-paired + {a}-fp32-paired-s20-59" for a in ("sac", "clac", "mirl")
    ]
    # the claims come from the verified fp32 entries only (docs/results.md keeps the bf16 record), one protocol at a
    # time: the paired re-evaluation (protocol 2) first, the protocol-1 record beside it; the same training run
    for name in paired:
        assert paper[name].protocol["eval_pairing"] == "start" and paper[name].trained_in == "0f1ed1d88c"
        assert paper[name].protocol["domains"]["pybullet/double_pendulum"]["eval_episodes"] == 500
    for name in more:  # 40 seeds numbered on from the base's 20, trained in a run of their own, the same protocol
        entry, base = paper[name], paper[name.removesuffix("-s20-59")]
        assert (entry.extends, entry.trained_in, entry.protocol["eval_pairing"]) == (base.name, "6ddc3f4232", "start")
        domain = entry.protocol["domains"]["pybullet/double_pendulum"]
        assert (domain["seeds"], domain["first_seed"], domain["eval_episodes"]) == (40, 20, 500)
        assert sorted(map(int, entry.seeds("deterministic")["pybullet/double_pendulum"]["extreme"])) == [*range(20, 60)]
    # an extension's policies are its own seeds' (20-59, numbered on from the base's): one draw per split re-runs
    extended = verification.rerun(root / "paper", paper["sac-fp32-paired-s20-59"], 1, random.Random(0))
    assert extended.problems == [] and extended.episodes >= 40 * 3 * 2
    # protocol 2's claims on all 60 seeds, each entry pooled with its extension (seeds paired within each run)
    pooled = (
        "(entries clac-fp32-paired + clac-fp32-paired-s20-59 (clac), mirl-fp32-paired + mirl-fp32-paired-s20-59 "
        "(mirl), sac-fp32-paired + sac-fp32-paired-s20-59 (sac); population, fp32, protocol 2 (paired draws); "
        "paired by seed within runs 0f1ed1d88c, 6ddc3f4232)"
    )
    before = (
        "(entries clac-fp32-paired (clac), mirl-fp32-paired (mirl), sac-fp32-paired (sac); population, fp32, "
        "protocol 2 (paired draws); paired by seed within run 0f1ed1d88c" + tables.BEFORE_EXTRA_SEEDS + ")"
    )
    assert pooled in readme and before in readme
    assert (
        "(entries clac-fp32 (clac), mirl-fp32 (mirl), sac-fp32 (sac); population, fp32, protocol 1 (each split's own "
        "draws); paired by seed within run 0f1ed1d88c)" in readme
    )
    # under the plan, protocol 2's primary comparison on PyBullet: inconclusive, centred on zero, on all 60 seeds
    # and, kept beside it, on the first 20 (docs/results.md)
    sixty, twenty = readme.split(pooled)[1].split("\n## ")[0], readme.split(before)[1].split("\n## ")[0]
    assert "| **primary** sac - clac, extreme gap | deterministic | -2.0 | [-17.3, 12.2] |" in sixty
    assert "**Claim 2, pybullet/double_pendulum: inconclusive** (the primary comparison is inconclusive)." in sixty
    assert "Training area CLAC / SAC 0.948 [0.881, 1.03] (BCa 95%, 60 seeds" in sixty
    assert "| **primary** sac - clac, extreme gap | deterministic | -0.6 | [-21.4, 21.3] |" in twenty
    assert "| clac-fp32 | force | 0.5 to 1.5 | 0.56 [0.524, 0.617] |" in readme  # CLAC's breaking point
    # at half the force CLAC keeps 0.22 of its return, SAC 0.71 and MIRL 0.82: their differences with CLAC's, paired
    # by seed and start, exclude 0 (docs/results.md)
    kept = "| force | 0.5 | 0.22 [0.10, 0.39] | 0.82 [0.44, 1.02] | +0.60 [+0.28, +0.83] | 0.71 [0.30, 1.02] | +0.49 "
    assert kept + "[+0.11, +0.81] |" in readme
    # the cross-sim board's PyBullet column is the same run: its entries pass the data checks, and their
    # policies and episodes are the paper board's byte for byte, so the re-run above covers them too
    cross, unreadable = checks.read_board(root, "cross-sim")
    held, problems = verification.checked_entries("cross-sim", schema.official_resolved("cross-sim"), cross, unreadable)
    pybullet = ["clac-pybullet-fp32", "mirl-pybullet-fp32", "sac-pybullet-fp32"]
    pybullet += [f"{a}-pybullet-fp32-paired" for a in ("clac", "mirl", "sac")]
    pybullet += [f"{a}-pybullet-fp32-paired-s20-59" for a in ("clac", "mirl", "sac")]  # since 2026-12-24
    mujoco_names = ["clac-mujoco-fp32", "mirl-mujoco-fp32", "sac-mujoco-fp32"]
    mujoco_paired = [f"{a}-mujoco-fp32-paired" for a in ("clac", "mirl", "sac")]
    mujoco_more = [f"{a}-mujoco-fp32-paired-s20-59" for a in ("clac", "mirl", "sac")]  # since 2026-12-25
    dmc_names = ["clac-dmc-fp32", "mirl-dmc-fp32", "sac-dmc-fp32"]
    dmc_paired = [f"{a}-dmc-fp32-paired" for a in ("clac", "mirl", "sac")]  # since 2026-12-24
    everything = [*pybullet, *mujoco_names, *mujoco_paired, *mujoco_more, *dmc_names, *dmc_paired]
    assert problems == {} and sorted(held) == sorted(everything)
    # the MuJoCo column's entries are their own run's (one run, so one entry's re-run checks that engine's
    # evaluation): one draw per mode and split of every seed of CLAC's re-run; SAC's and MIRL's pass the data checks
    mujoco = verification.rerun(root / "cross-sim", held["clac-mujoco-fp32"], 1, random.Random(0))
    assert mujoco.problems == [] and mujoco.episodes >= 20 * 3 * 2
    # its protocol-2 re-evaluation (paired draws, 500 per split) re-runs to its numbers too, one draw per split
    paired_mujoco = verification.rerun(root / "cross-sim", held["clac-mujoco-fp32-paired"], 1, random.Random(0))
    assert paired_mujoco.problems == [] and paired_mujoco.episodes >= 20 * 3 * 2
    for name in [*mujoco_paired, *dmc_paired]:
        protocol = held[name].protocol
        (domain,) = protocol["domains"]
        assert protocol["eval_pairing"] == "start" and protocol["domains"][domain]["eval_episodes"] == 500
        assert held[name].trained_in == held[name.removesuffix("-paired")].run_hash  # the same policies
    for name in mujoco_more:  # the plan's 40 extra seeds of each 20-seed MuJoCo entry, one run, paired draws
        assert held[name].extends == name.removesuffix("-s20-59") and held[name].protocol["eval_pairing"] == "start"
        assert held[name].run_hash == held[mujoco_more[0]].run_hash
    for name in mujoco_names:  # 20 seeds, swept over the four factors, as the PyBullet column
        entry = held[name]
        assert entry.budget == {"mujoco/double_pendulum": 50_000}
        assert (entry.trainer, entry.precision) == ("population", "fp32")
        assert set(entry.sweeps["deterministic"]["mujoco/double_pendulum"]) >= {
            json.dumps({p: 0.5}, separators=(",", ":")) for p in ("force", "gravity", "pole1_mass", "pole2_mass")
        }
    cross_readme = (root / "cross-sim" / "README.md").read_text()
    # under the plan, protocol 2's primary comparison on MuJoCo: inconclusive (protocol 1's said contradicted, -157;
    # docs/results.md)
    assert "| **primary** sac - clac, extreme gap | deterministic | -6.7 | [-25.0, 6.45] |" in cross_readme
    # at the plan's 60 seeds (the extensions pooled) it is contradicted: CLAC's extreme gap is the larger, and two
    # secondary comparisons (MIRL's extreme gaps) are Holm-significant against the paper too (docs/results.md)
    assert "| **primary** sac - clac, extreme gap | deterministic | -16.0 | [-27.3, -6.8] |" in cross_readme
    assert (
        "**Claim 2, mujoco/double_pendulum: contradicted** (the primary comparison lies below 0; Holm-significant "
        "against: mirl extreme deterministic, mirl extreme stochastic)." in cross_readme
    )
    assert "| **primary** sac - clac, extreme gap | deterministic | -157 | [-231, -83] |" in cross_readme
    # its PyBullet column pools the extra seeds as the paper board does: the same 60-seed primary
    assert "| **primary** sac - clac, extreme gap | deterministic | -2.0 | [-17.3, 12.2] |" in cross_readme
    assert "## Across domains: probability of improvement (population, fp32, protocol 2)" in cross_readme
    # with each group's performance profiles over the two pendulums someone balances (dm_control's left out)
    assert cross_readme.count("Performance profiles: the fraction of an agent's seeds") == 2
    assert "Domains: mujoco/double_pendulum, pybullet/double_pendulum; left out: dmc/double_pendulum" in cross_readme
    cross_page = (root / "cross-sim" / "index.html").read_text()
    assert cross_page.count('aria-label="performance profiles across domains, ') == 2 * 3  # groups x splits
    # MuJoCo's claims are judged beside PyBullet's, over the same comparisons (all three agents on both)
    assert "**Claim 2, mujoco/double_pendulum (deterministic evaluation): inconclusive.**" in cross_readme
    # dm_control, where no agent balances, is not judged in any claim, under either rule; the engines' labels are
    # side by side, never read as agreeing or differing
    assert (
        "each engine's verdict: mujoco inconclusive, pybullet inconclusive; dmc not judged "
        "(labels side by side, not a test of a difference between engines)." in cross_readme
    )
    assert "| extreme gap (other - CLAC) | mirl | 5.83 [-2.38, 15.1] | 20 | not judged (at the paper's" in cross_readme
    assert "**Claim 2, dmc/double_pendulum (deterministic evaluation): not judged.**" in cross_readme
    # dm_control's paired re-evaluation, on the board since 2026-12-24: not judged under the plan either (no seed
    # competent), in each protocol's section, and left out of the profiles and the probability of improvement
    # (three groups of claims: protocol 2 on all seeds, protocol 1, and protocol 2 before PyBullet's extra seeds)
    assert cross_readme.count("**Claim 2, dmc/double_pendulum: not judged**") == 3
    assert "Competent seeds (deterministic train mean at least 500): clac 0 of 20 (failure rate 100%" in cross_readme
    assert "| 1 | clac-dmc-fp32-paired | clac | 20 | 390.08 [384.6, 395.1] |" in cross_readme
    assert cross_readme.count("; left out: dmc/double_pendulum (no one learned)") == 2
    assert "**Claim 3, dmc/double_pendulum (training curves): not judged.**" in cross_readme
    assert "agree" not in cross_readme
    # the analysis plan's claims beside the protocol-1 rule's (docs/analysis-plan.md)
    protocol_1 = cross_readme.split("protocol 1 (each split's own draws); paired by seed within runs")[-1]  # 3 engines
    plan = protocol_1.split("#### Under the analysis plan (docs/analysis-plan.md)")[1].split("\n## ")[0]
    assert "**Claim 2, dmc/double_pendulum: not judged**" in plan
    assert "| **primary** sac - clac, extreme gap | deterministic |" in plan
    assert "| claim | domain | mode | the protocol-1 rule | the analysis plan |" in plan
    # every agent cleared the floor on both engines (doing nothing: 88 on MuJoCo, 330 on PyBullet), so all is judged
    assert "the better of doing nothing (87.58) and uniform random actions (43.54)" in cross_readme
    assert "the better of doing nothing (329.7) and uniform random actions (310.1)" in cross_readme
    old_rule = cross_readme.split("#### Under the analysis plan")[0]
    assert "(did not learn)" not in cross_readme and "| not judged |" not in old_rule  # dmc's say why
    # on force, CLAC and MIRL break before SAC
    assert "| clac-mujoco-fp32 | force | 0.5 to 1.5 | 0.645 [0.639, 0.65] |" in cross_readme
    assert "| sac-mujoco-fp32 | force | 0.5 to 1.5 | 0.549 [0.547, 0.552] |" in cross_readme
    assert "| mirl-mujoco-fp32 | force | 0.5 to 1.5 | 0.662 [0.647, 0.686] |" in cross_readme
    # dm_control: SAC clears the floor (its train mean 380 [372, 388] against doing nothing's 310) but is far from
    # balancing (~1,000), so its half-nominal line (184) lies under the floor: its never-breaking sweep is marked
    for name in dmc_names:
        entry = held[name]
        assert entry.budget == {"dmc/double_pendulum": 50_000} and (entry.trainer, entry.precision) == (
            "population",
            "fp32",
        )
        assert entry.cpu == "AVX2" and entry.protocol["domains"]["dmc/double_pendulum"]["revision"] == 2
    assert "| sac-dmc-fp32 | sac | 20 | 380.45 [371.6, 387.8] |" in cross_readme
    assert "| clac-dmc-fp32 | clac | 20 | 385.63 [380.0, 390.0] |" in cross_readme
    assert "| mirl-dmc-fp32 | mirl | 20 | 336.66 [322.4, 352.8] |" in cross_readme  # above the floor (310), barely
    page = (root / "cross-sim" / "index.html").read_text()
    assert page.count("floor: a trivial policy (310) ‡") == 4  # drawn in dm_control's four sweep charts only
    assert (
        "| force | 0.5 | 0.99 [0.94, 1.04] ‡ | 0.96 [0.92, 1.00] ‡ | -0.03 [-0.10, +0.03] | 1.00 [0.96, 1.03] ‡ |"
        in cross_readme
    )  # kept, marked
    assert "| sac-dmc-fp32 | force | 0.5 to 1.5 | < 0.5 [< 0.5, < 0.5] ‡ | > 1.5 [> 1.5, > 1.5] ‡ |" in cross_readme
    assert "‡ the line (0.5 of the nominal return) is at or under the floor, the better of doing nothing (309.7)" in (
        cross_readme
    )
    assert "| clac-mujoco-fp32 | gravity | 0.5 to 1.5 | < 0.5 [< 0.5, < 0.5] |" in cross_readme  # clears it: unmarked
    for agent, suffix in [(a, s) for a in ("clac", "mirl", "sac") for s in ("", "-paired")]:
        mine, theirs = held[f"{agent}-pybullet-fp32{suffix}"], paper[f"{agent}-fp32{suffix}"]
        assert (mine.episodes, mine.per_seed, mine.sweeps) == (theirs.episodes, theirs.per_seed, theirs.sweeps)
        assert (root / "cross-sim" / mine.policies.file).read_bytes() == (
            root / "paper" / theirs.policies.file
        ).read_bytes()
        assert mine.policies.sha256 == theirs.policies.sha256


def rewrite(path, change):
    """Edit an entry and recompute its summaries, as a careful forger would, so it agrees with itself."""
    entry = json.loads(path.read_text())
    change(entry)
    entry["scores"] = {
        mode: {d: schema.summarise(p, entry.get("episodes", {}).get(mode, {}).get(d)) for d, p in by_domain.items()}
        for mode, by_domain in entry["per_seed"].items()
    }
    path.write_text(json.dumps(entry))


def edit(path, change):
    """Edit an entry's file and nothing else."""
    entry = json.loads(path.read_text())
    change(entry)
    path.write_text(json.dumps(entry))


def test_verify_checks_the_protocol_as_submit_does(boards):
    def one_seed(entry):  # claims the official suite hash with half the seeds
        for splits in entry["per_seed"]["deterministic"].values():
            for seeds in splits.values():
                seeds.pop("1")

    rewrite(boards / "smoke" / "sac.json", one_seed)
    rewrite(boards / "smoke" / "clac.json", lambda e: e["per_seed"]["deterministic"].pop("nchain"))
    rewrite(boards / "smoke" / "td3-example.json", lambda e: e["budget"].update(nchain=100))
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1
    assert "entry 'sac' does not hold" in result.stderr
    assert "nchain/extreme: 1 seeds (0); the suite requires seeds 0-1" in result.stderr
    assert "is not the official 'smoke' suite's for its domains (pybullet/double_pendulum)" in result.stderr
    assert "nchain: budget 100 steps, the suite's is 200" in result.stderr


def test_a_nan_entry_fails_verify_and_never_reorders_the_board(boards):
    before = cli("leaderboard", "show", "smoke", "--boards", str(boards))
    assert before.returncode == 0, before.stderr
    ranked_before = (boards / "smoke" / "README.md").read_text().split("## pybullet/double_pendulum")[1]

    def nan_seed(entry):
        entry["per_seed"]["deterministic"]["pybullet/double_pendulum"]["extreme"]["0"] = float("nan")

    rewrite(boards / "smoke" / "clac.json", nan_seed)
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1 and "non-finite per-seed scores (extreme/seed 0 = nan)" in result.stderr
    shown = cli("leaderboard", "show", "smoke", "--boards", str(boards))
    assert shown.returncode == 0 and "left out clac:" in shown.stderr
    readme = (boards / "smoke" / "README.md").read_text()
    board = readme.split("## pybullet/double_pendulum")[1].split("## Entries left out")[0]
    rows = [line.split("|")[2].strip() for line in board.splitlines() if line.startswith("| ")][1:]
    order_before = [line.split("|")[2].strip() for line in ranked_before.splitlines() if line.startswith("| ")][1:]
    assert rows == [n for n in order_before if n != "clac"]
    assert "- clac: pybullet/double_pendulum: non-finite" in readme

    entries, _ = checks.read_board(boards, "smoke")
    ranked = [n for n, _ in tables.ranking(entries, "pybullet/double_pendulum", "extreme.mean")]
    assert ranked[-1] == "clac"  # even ranked directly, a NaN sorts after every number


def test_markdown_boards_escape_html_and_table_pipes(boards):
    def hostile(entry):
        entry["agent"]["name"] = "<script>alert(1)</script>|evil"
        entry["machine"] = "box | 2 cores <b>"

    entry_path = boards / "smoke" / "td3-example.json"
    rewrite(entry_path, hostile)
    assert cli("leaderboard", "verify", "smoke", "--boards", str(boards)).returncode == 0
    result = cli("leaderboard", "show", "smoke", "--boards", str(boards))
    assert result.returncode == 0, result.stderr
    readme = (boards / "smoke" / "README.md").read_text()
    assert "<script>" not in readme and "<b>" not in readme
    assert "&lt;script&gt;alert(1)&lt;/script&gt;\\|evil" in readme and "box \\| 2 cores &lt;b&gt;" in readme
    header = next(line for line in readme.splitlines() if line.startswith("| rank"))
    row = next(line for line in readme.splitlines() if "td3-example" in line)
    cells = [c for c in re.split(r"(?<!\\)\|", row)]
    assert len(cells) == len(header.split("|"))  # no cell was split by a pipe in the text
    html = (boards / "smoke" / "index.html").read_text()
    assert "<script>alert" not in html and "&lt;script&gt;alert(1)&lt;/script&gt;|evil" in html


def test_one_bad_file_is_left_out_with_its_reason_and_the_rest_render(boards):
    board = boards / "smoke"
    entry = json.loads((board / "sac.json").read_text())
    entry["name"] = "x-seed"
    train = entry["per_seed"]["deterministic"]["nchain"]["train"]
    train["x"] = train.pop("0")
    (board / "x-seed.json").write_text(json.dumps(entry))  # once `invalid literal for int()` for every entry
    many = json.loads((board / "sac.json").read_text())
    many["name"] = "many-seeds"
    many["per_seed"]["deterministic"]["nchain"]["train"] = {str(s): 1.0 for s in range(schema.MAX_SEEDS + 1)}
    (board / "many-seeds.json").write_text(json.dumps(many))
    with (board / "huge.json").open("w") as f:  # once read whole into memory
        f.write('{"name": "huge", "description": "' + " " * schema.MAX_ENTRY_BYTES + '"}')
    (board / "zero.json").symlink_to("/dev/zero")  # once a MemoryError
    (board / "folder.json").mkdir()
    verify = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    text = " ".join(verify.stderr.split())
    assert verify.returncode == 1 and "Traceback" not in text
    assert "entry 'x-seed' does not hold" in text and "seed 'x' is not a non-negative integer" in text
    assert "entry 'many-seeds' does not hold" in text and "more than a board takes" in text
    assert "entry 'huge' does not hold: too large" in text
    assert "entry 'zero' does not hold: not a regular file" in text
    assert "entry 'folder' does not hold: not a regular file" in text
    for good in ("'clac'", "'sac'", "'td3-example'"):
        assert good not in text
    show = cli("leaderboard", "show", "smoke", "--boards", str(boards))
    assert show.returncode == 0, show.stderr
    readme = (board / "README.md").read_text()
    assert all(f"| {name} |" in readme for name in ("clac", "sac", "td3-example"))
    for bad in ("x-seed", "many-seeds", "huge", "zero", "folder"):
        assert f"left out {bad}:" in " ".join(show.stderr.split())


def test_an_unknown_ranking_split_is_refused_before_anything_is_written(boards):
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    before = {p.name: p.read_bytes() for p in (boards / "smoke").iterdir()}
    result = cli("leaderboard", "show", "smoke", "--by", "medium.iqm", "--boards", str(boards))
    assert result.returncode == 2
    assert "unknown split 'medium'" in result.stderr and "train, random, extreme" in result.stderr
    assert {p.name: p.read_bytes() for p in (boards / "smoke").iterdir()} == before


def test_a_second_entry_of_an_agent_is_shown_and_the_claims_say_which_they_used(boards, monkeypatch):
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    board = boards / "smoke"
    copy = json.loads((board / "sac.json").read_text())
    copy["name"], copy["submitted"] = "a-sac-copy", "2020-01-01T00:00:00+00:00"  # older, first in file order
    copy["policies"]["file"] = "a-sac-copy.policies.npz"
    shutil.copy(board / "sac.policies.npz", board / "a-sac-copy.policies.npz")
    (board / "a-sac-copy.json").write_text(json.dumps(copy))
    result = cli("leaderboard", "show", "smoke", "--boards", str(boards))
    assert result.returncode == 0, result.stderr
    readme = (board / "README.md").read_text()
    assert "| a-sac-copy |" in readme and "| sac |" in readme  # both ranked
    heading = " ".join(line for line in readme.splitlines() if line.startswith("## The paper's claims"))
    assert "sac (sac)" in heading  # once SAC was silently dropped from the claims
    used = "a-sac-copy also sac, not used (the claims take, per domain, the entry with the most seeds, then the newest)"
    assert used in heading
    assert "**Claim 2, pybullet/double_pendulum (deterministic evaluation): " in readme


def only(e, domain, as_domain=None):
    """Entry ``e`` cut down to ``domain``'s results, filed under ``as_domain`` (default: the same name)."""

    def keep(by_domain):
        return {as_domain or d: v for d, v in by_domain.items() if d == domain}

    modes = {k: {m: keep(v) for m, v in getattr(e, k).items()} for k in ("per_seed", "scores", "episodes")}
    return e.model_copy(update={**modes, "training": keep(e.training), "budget": keep(e.budget)})


def per_engine_entries(boards):
    """CLAC's and SAC's smoke entries, whole and cut into one entry per domain (``sac-nchain``, ...), as a
    board of one run per engine holds them."""
    board = boards / "smoke"
    whole = {a: schema.Entry.model_validate_json((board / f"{a}.json").read_text()) for a in ("clac", "sac")}
    engines = ("nchain", "pybullet/double_pendulum")
    return whole, {f"{a}-{d.split('/')[0]}": only(e, d) for a, e in whole.items() for d in engines}


def test_the_claims_of_a_board_of_per_engine_entries_take_each_domain_from_the_entry_that_has_it(boards, monkeypatch):
    """The cross-sim board holds one run per engine, so each agent has one entry per domain: the claims must
    cover every domain (once only the domains of one entry per agent were judged) and equal those of the
    whole-run entries."""
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    whole, split = per_engine_entries(boards)
    [(label, found)] = tables.board_claims("smoke", split)
    [(_, expected)] = tables.board_claims("smoke", whole)
    assert {(c["claim"], c["domain"], c["mode"]) for c in found} == {
        (1, "nchain", "training"),
        (2, "pybullet/double_pendulum", "deterministic"),
        (2, "pybullet/double_pendulum", "stochastic"),
        (3, "pybullet/double_pendulum", "training"),
    }
    assert json.dumps(found, sort_keys=True) == json.dumps(expected, sort_keys=True)
    run = whole["clac"].run_hash
    assert label == (
        "clac-nchain + clac-pybullet (clac), sac-nchain + sac-pybullet (sac); population, fp32; paired by seed "
        f"within run {run}"
    )


# --- entries are checked against their own policies (issue 18, class 2) ----------------------------


def forge(path, change):
    """Change an entry's episode returns and recompute everything made of them (per-seed means, summaries),
    as a careful forger would: the entry agrees with itself in every number."""
    import numpy as np

    entry = json.loads(path.read_text())
    for mode, by_domain in entry["episodes"].items():
        for domain, by_split in by_domain.items():
            for split, by_seed in by_split.items():
                for seed, returns in by_seed.items():
                    by_seed[seed] = [change(split, r) for r in returns]
                    entry["per_seed"][mode][domain][split][seed] = float(np.mean(by_seed[seed]))
            entry["scores"][mode][domain] = schema.summarise(entry["per_seed"][mode][domain])
    path.write_text(json.dumps(entry))


def test_a_fabricated_entry_agreeing_with_itself_fails_verify_by_re_evaluation(boards, monkeypatch):
    """3,000 added to CLAC's random and extreme returns, every mean and summary recomputed: once this
    verified and flipped claim 2. Its policies do not give those returns."""
    forge(boards / "smoke" / "clac.json", lambda split, r: r + 3000.0 if split != "train" else r)
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1
    text = " ".join(result.stderr.split())
    assert "entry 'clac' does not hold" in text
    assert "re-run episodes do not give the stored returns" in text
    pairs = re.findall(r"re-run (-?[0-9.e+-]+), stored (-?[0-9.e+-]+)", text)
    assert pairs and all(float(b) - float(a) == pytest.approx(3000.0) for a, b in pairs)
    assert "sac: 48 episodes re-run from its policies gave the stored returns" in text
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    readme = (boards / "smoke" / "README.md").read_text()
    assert "- clac: " in readme.split("## Entries left out")[1]  # left out, not ranked
    assert "## The paper's claims" not in readme  # no CLAC entry left to compute them from


def test_verify_takes_another_cpus_rounding_and_says_so_but_not_a_larger_change(boards):
    """fp32 returns re-run on another instruction set differ in their last bits (1.6e-5 relative at worst,
    measured on the PyBullet fp32 entries): within RETURN_TOLERANCE the entry holds and verify says how far
    apart the returns were; beyond it, it does not hold."""
    original = (boards / "smoke" / "clac.json").read_text()
    forge(boards / "smoke" / "clac.json", lambda split, r: r + 3e-5 * max(1.0, abs(r)))
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--full")
    text = " ".join(result.stderr.split())
    assert result.returncode == 0, text
    assert re.search(
        r"clac: \d+ episodes re-run from its policies gave the stored returns \(to 3\.0e-05 relative", text
    )
    # the untouched entry, re-run on the machine that made it: the same bits, nothing to report
    assert re.search(r"sac: \d+ episodes re-run from its policies gave the stored returns(?! \(to)", text)
    (boards / "smoke" / "clac.json").write_text(original)
    forge(boards / "smoke" / "clac.json", lambda split, r: r + 2e-4 * max(1.0, abs(r)) if split == "extreme" else r)
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1 and "entry 'clac' does not hold" in result.stderr


def test_an_entry_records_the_cpu_kind_its_policy_files_were_evaluated_on(run_dir, tmp_path):
    """Each policy file records the CPU kind of the worker that evaluated it, and submit takes theirs, not the
    submitting machine's: a run carried elsewhere keeps what made its numbers."""
    copy = shutil.copytree(run_dir, tmp_path / run_dir.name)
    files = sorted((copy / "policies").glob("*sac-*.npz"))
    assert files and all(policies.evaluated_on(copy, f.stem) == policies.cpu_kind() for f in files)
    for f in files:
        arrays, meta = policy_data.from_bytes(f.read_bytes())
        f.write_bytes(policy_data.to_bytes(arrays, {**meta, "cpu": "ELSEWHERE"}))
    root = tmp_path / "leaderboards"
    done = cli("submit", str(copy), "--name", "sac", "--agent", "sac", "--boards", str(root), "--machine", "m")
    assert done.returncode == 0, done.stderr
    assert json.loads((root / "smoke" / "sac.json").read_text())["cpu"] == "ELSEWHERE"


def _one_episode(path, change):
    """``change`` applied to the first extreme return of the entry's first seed, domain and mode only."""
    seen = []

    def once(split, r):
        seen.append(split)
        return change(r) if split == "extreme" and seen.count("extreme") == 1 else r

    forge(path, once)


def _swap_two_draws(path):
    """The first extreme seed's draws 0 and 1 swapped: episodes that differ, numbers that print the same."""
    entry = json.loads(path.read_text())
    returns = next(iter(entry["episodes"]["deterministic"]["pybullet/double_pendulum"]["extreme"].values()))
    assert returns[0] != returns[1]
    returns[0], returns[1] = returns[1], returns[0]
    path.write_text(json.dumps(entry))


def _say_cpu(path, kind):
    entry = json.loads(path.read_text())
    entry["cpu"] = kind
    path.write_text(json.dumps(entry))


def test_one_edited_episode_fails_a_full_verify_whatever_the_entry_says_its_cpu_was(boards):
    """One episode +3,000 with every mean and summary recomputed: on the entry's own CPU kind, with no CPU kind
    recorded (once the tolerant mode), and naming another kind, verify --full refuses it. Off its kind the
    re-run returns are put in place and the board would print other numbers: that is what it says."""
    path = boards / "smoke" / "clac.json"
    assert json.loads(path.read_text())["cpu"] == policies.cpu_kind()  # what the run's policy files record
    original = path.read_text()
    _one_episode(path, lambda r: r + 3000.0)
    edited = path.read_text()
    for kind in (policies.cpu_kind(), "", "ANOTHER_KIND"):
        path.write_text(edited)
        _say_cpu(path, kind)
        result = cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--full")
        text = " ".join(result.stderr.split())
        assert result.returncode == 1 and "entry 'clac' does not hold" in text, (kind, text)
        assert "Traceback" not in text
        if kind == "ANOTHER_KIND":
            assert "the board would print" in text and "lines differently" in text
            assert re.search(r"1 of \d+ re-run episodes came out differently on this machine", text)
            assert re.search(r"extreme seed \d+ draw 0: re-run -?[0-9.]+, stored -?[0-9.]+", text)
        else:
            assert "re-run episodes do not give the stored returns" in text
    path.write_text(original)
    _say_cpu(path, "")  # an honest entry that records no kind: re-run to the bit, and it holds
    assert cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--full").returncode == 0


def test_off_its_cpu_kind_an_entry_holds_when_its_differing_episodes_print_the_same(boards):
    """On another CPU kind a chaotic episode can round into another episode. Verify lists each such episode by
    seed and draw, puts its re-run return in place, and the entry holds only if the board prints every number,
    rank and claim as before: two draws of one seed swapped change no printed number (a seed's mean, the pooled
    tails), so that entry holds; --strict, or the entry's own kind, requires every episode to the bit."""
    path = boards / "smoke" / "clac.json"
    _swap_two_draws(path)
    _say_cpu(path, "ANOTHER_KIND")
    elsewhere = cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--full")
    text = " ".join(elsewhere.stderr.split())
    assert elsewhere.returncode == 0, text
    found = re.search(r"clac: (\d+) of (\d+) episodes re-run from its policies gave the stored returns", text)
    assert found and int(found[2]) - int(found[1]) == 2
    assert (
        f"2 came out differently on this CPU kind ({policies.cpu_kind()}; the entry was made on ANOTHER_KIND)" in text
    )
    assert "prints every number, rank and claim as before" in text
    assert len(re.findall(r"extreme seed \d+ draw [01]: re-run -?[0-9.]+, stored -?[0-9.]+", text)) == 2
    strict = cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--full", "--strict")
    assert strict.returncode == 1 and "entry 'clac' does not hold" in strict.stderr
    shown = cli("leaderboard", "show", "smoke", "--boards", str(boards), "--sample", "100")
    assert shown.returncode == 0 and "kept clac: 2 re-run episodes came out differently" in " ".join(
        shown.stderr.split()
    )
    assert "## Entries left out" not in (boards / "smoke" / "README.md").read_text()
    _say_cpu(path, policies.cpu_kind())
    here = cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--full")
    assert here.returncode == 1 and "entry 'clac' does not hold" in here.stderr


def test_printed_numbers_move_with_one_episode_and_not_with_a_swap(submitted):
    """What verify compares off an entry's CPU kind: the page's every number and each ranking."""
    entries, _ = checks.read_board(submitted, "smoke")
    before = verification.printed("smoke", entries)
    clac = entries["clac"]
    domain = "pybullet/double_pendulum"
    seed = next(iter(clac.episodes["deterministic"][domain]["extreme"]))
    stored = clac.episodes["deterministic"][domain]["extreme"][seed]
    swap = [
        verification.Changed("episodes", "deterministic", domain, "extreme", int(seed), 0, stored[1], stored[0]),
        verification.Changed("episodes", "deterministic", domain, "extreme", int(seed), 1, stored[0], stored[1]),
    ]
    swapped = verification.with_reruns(clac, swap)
    assert verification.printed("smoke", {**entries, "clac": swapped}) == before
    moved = verification.with_reruns(clac, swap[:1])
    assert (
        moved.per_seed["deterministic"][domain]["extreme"][seed]
        != clac.per_seed["deterministic"][domain]["extreme"][seed]
    )
    assert verification.printed("smoke", {**entries, "clac": moved}) != before


def test_a_printed_number_may_round_to_its_neighbour_but_not_move_further():
    """Off an entry's CPU kind a number may move by the tolerance and one step of its last printed digit: the
    MuJoCo board's -135.52 re-ran to -135.50 and printed -135 for -136 (docs/submitting.md); two steps, or a
    word, is a change."""
    same = verification._same_line
    line = "| mirl - clac, random gap | stochastic | 19 | [{}, 197] | 0.827 |"
    assert same(line.format(-136), line.format(-135), 0.94)
    assert not same(line.format(-137), line.format(-135), 0.94)
    assert same("| 0.524 |", "| 0.525 |", 0.0) and not same("| 0.524 |", "| 0.526 |", 0.0)
    assert same("| 9,360.2 |", "| 9,361.1 |", 0.94) and not same("| 9,360.2 |", "| 9,361.3 |", 0.94)
    assert same("1.6e-05", "1.7e-05", 0.0) and not same("1.6e-05", "1.8e-05", 0.0)
    assert not same("| supported |", "| inconclusive |", 0.94)


def test_a_sampled_verify_states_its_draws_and_full_reruns_every_episode(boards):
    sampled = cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--sample", "1", "--sample-seed", "5")
    assert sampled.returncode == 0, sampled.stderr
    text = " ".join(sampled.stderr.split())
    assert "1 random draws per domain, mode and split (--sample-seed 5)" in text
    assert "clac: 24 episodes re-run" in text  # 2 domains x 2 modes x 3 splits x 2 seeds x 1 draw
    full = cli("leaderboard", "verify", "smoke", "--boards", str(boards), "--full")
    assert full.returncode == 0 and "re-run on every draw" in " ".join(full.stderr.split())


def test_edited_policies_fail_verify(boards):
    policies_file = boards / "smoke" / "sac.policies.npz"
    data = bytearray(policies_file.read_bytes())
    data[len(data) // 2] ^= 0xFF
    policies_file.write_bytes(bytes(data))
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1 and "does not match the entry's digest" in result.stderr
    # policies swapped for another entry's, with the digest and size updated to match
    shutil.copy(boards / "smoke" / "clac.policies.npz", policies_file)
    entry = json.loads((boards / "smoke" / "sac.json").read_text())
    entry["policies"]["sha256"] = __import__("hashlib").sha256(policies_file.read_bytes()).hexdigest()
    entry["policies"]["bytes"] = policies_file.stat().st_size
    (boards / "smoke" / "sac.json").write_text(json.dumps(entry))
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1 and "re-run episodes do not give the stored returns" in result.stderr


def _without_policies(boards, name, reason):
    path = boards / "smoke" / f"{name}.json"
    entry = json.loads(path.read_text())
    entry.pop("policies")
    entry["unverified_reason"] = reason
    path.write_text(json.dumps(entry))
    (boards / "smoke" / f"{name}.policies.npz").unlink()
    return path


def test_a_plug_in_entry_without_policies_is_unverified_and_takes_no_part_in_the_claims(boards, monkeypatch):
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    _without_policies(boards, "td3-example", "the agent overrides predict")
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 0, result.stderr
    text = " ".join(result.stderr.split())
    assert "td3-example: unverified: per-seed numbers taken on trust (no policies to re-run: the agent" in text
    assert "3 entries verified (2 re-run" in text and "1 unverified)" in text
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    readme = (boards / "smoke" / "README.md").read_text()
    row = next(line for line in readme.splitlines() if line.startswith("| ") and "| td3-example |" in line)
    assert row.startswith("| 1 | td3-example |") and "| on trust |" in row  # ranked apart, not among the verified
    sections = readme.split("\n## ")[1:]
    ranked = [s for s in sections if "| rank |" in s]
    assert ranked and all(tables.TRUSTED_NOTE in s for s in ranked)  # in every domain, its own table, under
    for section in ranked:  # the verified entries'
        verified, trusted = section.split(tables.TRUSTED_NOTE)
        assert "| clac |" in verified and "| sac |" in verified and "| td3-example |" not in verified
        assert "| 1 | td3-example |" in trusted and "| re-run |" not in trusted.split("Ran on:")[0]
    assert "## Unverified entries" in readme
    page = (boards / "smoke" / "index.html").read_text()
    assert page.count("<table class='board'") == 2 * len(ranked) and "-trusted'" in page


def test_a_built_in_agents_entry_always_carries_its_policies(boards, run_dir, tmp_path):
    """A built-in agent's entry without policies ("the agent overrides predict", never true of one) and every
    return +3,000 once ranked first on trust. Verify refuses it, as it does a schema-1 entry that is not one of
    the shipped ones (anyone can write one; no one can re-run it), and submit refuses a run without them."""
    path = _without_policies(boards, "clac", "the agent overrides predict")
    forge(path, lambda split, r: r + 3000.0)
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    text = " ".join(result.stderr.split())
    assert result.returncode == 1 and "entry 'clac' does not hold" in text
    assert "the built-in agent 'clac' without its policies (the agent overrides predict)" in text
    assert "Traceback" not in text
    entry = json.loads(path.read_text())
    for key in ("protocol", "episodes", "unverified_reason"):
        entry.pop(key)
    entry["schema_version"] = 1  # in the layout of the entries made before policies were kept
    entry["per_seed"], entry["scores"] = entry["per_seed"]["deterministic"], entry["scores"]["deterministic"]
    path.write_text(json.dumps(entry))
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    text = " ".join(result.stderr.split())
    assert result.returncode == 1 and "entry 'clac' does not hold" in text
    assert "a schema-1 entry (no episodes, no policies: nothing to re-run) is taken only as one of the shipped" in text
    entry = json.loads((boards / "smoke" / "sac.json").read_text())  # a built-in posing as a plug-in
    entry["agent"]["source"] = "entry-point"
    (boards / "smoke" / "sac.json").write_text(json.dumps(entry))
    relabelled = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert relabelled.returncode == 1 and "its agent 'sac' is 'builtin', not 'entry-point'" in relabelled.stderr
    copy = shutil.copytree(run_dir, tmp_path / run_dir.name)
    for f in (copy / "policies").glob("*sac-*.npz"):
        f.unlink()
    root = tmp_path / "fresh"
    done = cli("submit", str(copy), "--name", "sac", "--agent", "sac", "--boards", str(root), "--machine", "m")
    assert done.returncode != 0 and "without its policies" in " ".join(done.stderr.split())
    assert not (root / "smoke" / "sac.json").exists()


def test_a_built_in_agent_must_run_with_the_official_suites_settings(boards, tmp_path):
    """A weakened SAC (lr 0.5, 2 hidden units) in a suite file named smoke: same protocol, same hash, and
    once accepted. The entry's config is compared with the shipped suite's."""
    from importlib import resources

    text = (resources.files("bench.suites") / "smoke.toml").read_text()
    weak = tmp_path / "smoke.toml"
    weak.write_text(
        text.replace("[agents.sac]", "[agents.sac]\nlearning_rate = 0.5\npolicy_kwargs = { net_arch = [2] }")
    )
    out = tmp_path / "runs"
    result = bench("run", "--suite", str(weak), "--agents", "sac", "--domains", "nchain", "--out", str(out))
    assert result.returncode == 0, result.stderr
    (run,) = out.iterdir()
    refused(
        ["submit", str(run), "--name", "weak-sac", "--boards", str(boards)],
        "the built-in agent 'sac' ran with",
    )
    path = boards / "smoke" / "sac.json"
    entry = json.loads(path.read_text())
    entry["agent"]["config"]["learning_rate"] = 0.5
    path.write_text(json.dumps(entry))
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1 and "the official 'smoke' suite's is" in " ".join(result.stderr.split())


def test_a_run_evaluated_only_stochastically_can_be_submitted(tmp_path):
    suite = tmp_path / "stoch.toml"
    suite.write_text(
        'name = "stoch"\nseeds = 2\neval_modes = ["stochastic"]\n[agent_defaults]\n'
        "policy_kwargs = { net_arch = [16, 16] }\nbatch_size = 16\nlearning_starts = 20\n"
        "[agents.sac]\n[domains.nchain]\nsteps = 60\ncoef = 0.5\neval_episodes = 2\n"
    )
    out, root = tmp_path / "runs", tmp_path / "boards"
    result = bench("run", "--suite", str(suite), "--out", str(out))
    assert result.returncode == 0, result.stderr
    (run,) = out.iterdir()
    submitted = cli("submit", str(run), "--name", "sac", "--boards", str(root))
    assert submitted.returncode == 0, submitted.stderr
    entry = json.loads((root / "stoch" / "sac.json").read_text())
    assert list(entry["per_seed"]) == ["stochastic"] and set(entry["per_seed"]["stochastic"]["nchain"]) == {
        "train",
        "random",
        "extreme",
    }
    verified = cli("leaderboard", "verify", "stoch", "--boards", str(root))
    assert verified.returncode == 0, verified.stderr
    assert cli("leaderboard", "show", "stoch", "--boards", str(root)).returncode == 0
    readme = (root / "stoch" / "README.md").read_text()
    assert "| re-run, stochastic |" in readme


# --- bench compare: two results of one protocol, seed by seed ---------------------------------------


def test_compare_pairs_a_run_with_its_own_entries_and_finds_no_difference(run_dir, boards):
    result = cli("compare", str(run_dir), str(boards / "smoke"), "--json")
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    assert {r["agent"] for r in found["rows"]} == {"clac", "sac", "examples.td3_agent:make_agent"}
    assert {r["mode"] for r in found["rows"]} == {"deterministic", "stochastic"}
    assert all(r["difference"] == 0.0 and r["verdict"] == "same" and r["n_seeds"] == 2 for r in found["rows"])
    assert found["claims"] and all(c["same"] for c in found["claims"])
    # the entries carry their episodes, as the run does: claim 2 is set side by side over seeds and draws
    assert {c["interval"] for c in found["claims"] if c["claim"] == 2} == {"seeds and draws"}
    text = cli("compare", str(run_dir), str(boards / "smoke")).stdout
    assert "0 of 36 cells differ at 95%." in text


def test_compare_finds_a_paired_difference_and_failed_seeds():
    from bench.boards import compare

    def side(shift, failing=()):
        seeds = {s: (10.0 if s in failing else 100.0 + s) + (shift if s not in failing else 0.0) for s in range(8)}
        scores = {"deterministic": {"pybullet/double_pendulum": {"sac": {"train": seeds, "extreme": seeds}}}}
        return {"label": f"shift {shift}", "scores": scores, "claims": []}

    result = compare.compare(side(0.0), side(25.0))
    cells = {r["split"]: r for r in result["rows"]}
    assert cells["train"]["verdict"] == "differ" and cells["train"]["difference"] == pytest.approx(25.0)
    assert cells["train"]["ci_low"] == pytest.approx(25.0)  # every seed moved by 25: no spread
    assert cells["train"]["seeds"][3] == {"seed": 3, "a": 103.0, "b": 128.0}  # each seed, A beside B
    assert "| 3 | 103 | 128 | 103 | 128 |" in compare.markdown(result)  # train A, B, then extreme A, B
    failing = compare.compare(side(0.0), side(0.0, failing=(3,)))
    assert failing["failures"] == [
        {"domain": "pybullet/double_pendulum", "agent": "sac", "a_failed": [], "b_failed": [3]}
    ]
    assert {r["verdict"] for r in failing["rows"]} == {"same"}  # one seed's collapse: the interval holds 0
    same = compare.compare(side(0.0), side(0.0))
    assert all(r["verdict"] == "same" for r in same["rows"])


def test_compare_lists_what_only_one_side_has():
    """An agent, a split or seeds that one side lacks are named, not silently left out of the comparison."""
    from bench.boards import compare

    seeds = {s: 100.0 + s for s in range(4)}
    a = {"deterministic": {"nchain": {"sac": {"train": seeds, "wide": seeds}, "clac": {"train": seeds}}}}
    b = {
        "deterministic": {"nchain": {"sac": {"train": {**seeds, 4: 1.0}}, "td3": {"train": seeds}}},
        "stochastic": {"nchain": {"sac": {"train": seeds}}},
    }
    result = compare.compare(*({"label": n, "scores": x, "claims": []} for n, x in (("A", a), ("B", b))))
    assert {(r["agent"], r["split"]) for r in result["rows"]} == {("sac", "train")}
    none = dict.fromkeys(("domain", "agent", "split", "seeds"))
    assert result["unpaired"] == [
        {**none, "mode": "deterministic", "domain": "nchain", "agent": "clac", "only_in": "A"},
        {"mode": "deterministic", "domain": "nchain", "agent": "sac", "split": "train", "seeds": [4], "only_in": "B"},
        {**none, "mode": "deterministic", "domain": "nchain", "agent": "sac", "split": "wide", "only_in": "A"},
        {**none, "mode": "deterministic", "domain": "nchain", "agent": "td3", "only_in": "B"},
        {**none, "mode": "stochastic", "only_in": "B"},
    ]
    text = compare.markdown(result)
    assert "| A | deterministic / nchain / clac |" in text and "| B | stochastic |" in text
    assert "| B | deterministic / nchain / sac / train: seeds 4 |" in text


def test_compare_judges_the_claims_of_both_sides_with_the_same_intervals():
    """A (entries without episodes: claim 2 over seeds only) against B (a run: over seeds and draws). The
    verdicts are compared like with like: B's claim 2 over seeds alone, beside A's."""
    from bench.boards import compare

    def claim(verdict, interval, low=0.5):
        row = {"quantity": "extreme gap (other - CLAC)", "versus": "sac", "estimate": 1.0, "ci_low": low}
        row |= {"ci_high": 1.5, "verdict": verdict, "interval": interval}
        return {"claim": 2, "domain": "d", "mode": "deterministic", "verdict": verdict, "comparisons": [row]}

    scores = {"deterministic": {"d": {"sac": {"train": {0: 1.0}}}}}
    a = {"label": "A", "scores": scores, "claims": [claim("contradicted", "seeds")]}
    a["claims_over_seeds"] = a["claims"]
    b = {"label": "B", "scores": scores, "claims": [claim("inconclusive", "seeds and draws")]}
    b["claims_over_seeds"] = [claim("contradicted", "seeds")]
    (row,) = compare.compare(a, b)["claims"]
    assert (row["a"], row["b"], row["same"], row["interval"]) == ("contradicted", "contradicted", True, "seeds")
    # the rows behind it printed as the boards print them: intervals over seeds only marked †
    assert "| sac | 1 [0.5, 1.5] † | contradicted | 1 [0.5, 1.5] † | contradicted |" in compare.markdown(
        compare.compare(a, b)
    )
    b["claims"] = [claim("inconclusive", "seeds and draws", low=-0.5)]
    a["claims"] = [claim("supported", "seeds and draws")]  # both over seeds and draws: those verdicts
    (row,) = compare.compare(a, b)["claims"]
    assert (row["a"], row["b"], row["same"], row["interval"]) == ("supported", "inconclusive", False, "seeds and draws")
    text = compare.markdown(compare.compare(a, b))
    assert "| 2 | d | deterministic | supported | inconclusive | no | seeds and draws |" in text
    # and the comparison behind each verdict, both sides' numbers
    behind = "| 2 | d | deterministic | extreme gap (other - CLAC) | sac | 1 [0.5, 1.5] | supported | 1 [-0.5, 1.5] |"
    assert f"{behind} inconclusive |" in text


def test_a_board_of_one_entry_per_agent_and_engine_puts_the_engines_claims_side_by_side(boards, monkeypatch):
    """The cross-sim board's shape: CLAC's and SAC's pendulum on two engines, each engine its own entries (here
    the PyBullet entries' numbers relabelled as a second engine). Its pages judge both engines and set them
    side by side, as report.md does for one run of both."""
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    # PyBullet's numbers under MuJoCo's name would meet MuJoCo's floor (what doing nothing scores there): the
    # learning check is test_claims's subject, and here it would judge one engine's returns by another's physics
    monkeypatch.setattr(claims, "floors", lambda protocol, domains: {})
    _, split = per_engine_entries(boards)
    pendulum = "pybullet/double_pendulum"
    entries = {f"{a}-pybullet": split[f"{a}-pybullet"] for a in ("clac", "sac")}
    mujoco = "mujoco/double_pendulum"  # the PyBullet numbers relabelled as a second engine
    entries |= {f"{a}-mujoco": only(split[f"{a}-pybullet"], pendulum, mujoco) for a in ("clac", "sac")}
    [(label, found)] = tables.board_claims("smoke", entries)
    assert {c["domain"] for c in found} == {pendulum, mujoco}
    groups = claims.across_engines(found)
    assert {(g["claim"], g["mode"]) for g in groups} == {(2, "deterministic"), (2, "stochastic"), (3, "training")}
    assert all(g["engines"] == ["mujoco", "pybullet"] for g in groups)
    assert all(g["summary"].startswith("each engine's verdict") for g in groups)
    view = tables.board("smoke", entries, "extreme.iqm", {}, not_run=[], found_claims=[(label, found)])
    text = tables.markdown(view)
    assert "### The claims across engines" in text and "| quantity | versus | mujoco | pybullet |" in text
    assert "across engines</h3>" in pages.page(view)


def test_an_engine_with_only_some_agents_entries_says_why_it_has_no_claims(boards, monkeypatch):
    """A cross-sim board part way: SAC's second-engine entry is in, CLAC's not yet. The claims stay on the
    first engine, and the label says the new entry is unused because its engine has no CLAC entry (not that
    another SAC entry was preferred)."""
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    _, split = per_engine_entries(boards)
    pendulum, mujoco = "pybullet/double_pendulum", "mujoco/double_pendulum"
    entries = {f"{a}-pybullet": split[f"{a}-pybullet"] for a in ("clac", "sac")}
    entries["sac-mujoco"] = only(split["sac-pybullet"], pendulum, mujoco)
    [(label, found)] = tables.board_claims("smoke", entries)
    assert {c["domain"] for c in found} == {pendulum}
    assert label.endswith(
        "; sac-mujoco also sac, not used: no clac entry on mujoco/double_pendulum yet, so no claims there"
    )


def test_compare_reads_a_board_of_per_engine_entries_domain_by_domain(boards, monkeypatch):
    """The cross-sim board has one entry per agent and engine: compare takes each domain from the entry that
    has it (once: "two entries of agent 'sac'"), and refuses two entries of an agent on one domain."""
    from bench.boards import compare

    whole, split = per_engine_entries(boards)
    monkeypatch.setattr(verification, "checked_entries", lambda *args: (dict(entries), []))
    entries = whole
    expected = compare._board_side(boards / "smoke", "", "whole")
    entries = split
    found = compare._board_side(boards / "smoke", "", "split")
    assert set(found["scores"]["deterministic"]) == {"nchain", "pybullet/double_pendulum"}
    assert json.dumps(found["scores"], sort_keys=True) == json.dumps(expected["scores"], sort_keys=True)
    for key in ("claims", "claims_over_seeds"):
        assert json.dumps(found[key], sort_keys=True) == json.dumps(expected[key], sort_keys=True)
    assert {c["domain"] for c in found["claims"]} == {"nchain", "pybullet/double_pendulum"}
    entries = {**split, "sac-again": split["sac-nchain"]}
    with pytest.raises(ValueError, match="two entries of agent 'sac' on nchain \\(sac-again, sac-nchain\\)"):
        compare._board_side(boards / "smoke", "", "twice")


def test_compare_names_an_input_it_cannot_read(tmp_path):
    refused(["compare", str(tmp_path), str(tmp_path)], "is neither a run directory")


def test_worst_case_and_cvar_are_in_entries_verified_and_rankable(boards):
    path = boards / "smoke" / "sac.json"
    entry = json.loads(path.read_text())
    cell = entry["scores"]["deterministic"]["pybullet/double_pendulum"]["extreme"]
    returns = entry["episodes"]["deterministic"]["pybullet/double_pendulum"]["extreme"]
    worst = [min(r) for r in returns.values()]
    assert cell["worst"] == pytest.approx(sum(worst) / len(worst))  # per seed, then across seeds
    assert cell["worst_ci_low"] <= cell["worst"] <= cell["worst_ci_high"] and cell["cvar10"] >= cell["worst"]

    entries, _ = checks.read_board(boards, "smoke")
    ranked = [n for n, _ in tables.ranking(entries, "nchain", "extreme.cvar10")]
    values = [entries[n].cells("deterministic")["nchain"]["extreme"].cvar10 for n in ranked]
    assert values == sorted(values, reverse=True)
    shown = cli("leaderboard", "show", "smoke", "--by", "extreme.cvar10", "--boards", str(boards))
    assert shown.returncode == 0, shown.stderr
    readme = (boards / "smoke" / "README.md").read_text()
    assert "extreme worst | extreme cvar10 |" in readme and "Ran on:" in readme

    def drop_tails(e):  # an entry written before the tail scores existed: filled in from its episodes
        for by_domain in e["scores"].values():
            for by_split in by_domain.values():
                for c in by_split.values():
                    for stat in ("worst", "worst_ci_low", "worst_ci_high", "cvar10", "cvar10_ci_low", "cvar10_ci_high"):
                        del c[stat]

    edit(path, drop_tails)
    assert cli("leaderboard", "verify", "smoke", "--boards", str(boards)).returncode == 0
    entries, _ = checks.read_board(boards, "smoke")
    assert entries["sac"].cells("deterministic")["pybullet/double_pendulum"]["extreme"].worst == pytest.approx(
        cell["worst"]
    )

    def edit_worst(e):
        e["scores"]["stochastic"]["nchain"]["random"]["cvar10"] = 0.0

    edit(path, edit_worst)
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    assert result.returncode == 1 and "entry 'sac' does not hold" in result.stderr
    assert "stochastic nchain/random/cvar10: stored 0.0 but its episodes give" in result.stderr


def test_a_run_goes_on_another_shipped_suites_board_that_runs_its_domains_alike(run_dir, tmp_path, monkeypatch):
    import copy

    smoke = schema.official_resolved("smoke")
    twin = {**copy.deepcopy(smoke), "suite": "smoke-twin"}  # the cross-sim board to smoke's paper, in small
    other = copy.deepcopy(twin)
    other["domains"]["nchain"]["eval_episodes"] = 5
    officials = {"smoke": smoke, "smoke-twin": twin, "smoke-other": other}
    monkeypatch.setattr(schema, "official_resolved", lambda suite, version=None: copy.deepcopy(officials.get(suite)))
    monkeypatch.setattr(schema, "list_suites", lambda: sorted(officials))
    boards = tmp_path / "boards"
    result = cli(
        "submit", str(run_dir), "--name", "sac", "--agent", "sac", "--board", "smoke-twin", "--boards", str(boards)
    )
    assert result.returncode == 0, result.stderr
    entry = json.loads((boards / "smoke-twin" / "sac.json").read_text())
    assert entry["suite"] == "smoke" and entry["suite_hash"] == schema.suite_hash(smoke)  # it keeps its own
    verified = cli("leaderboard", "verify", "smoke-twin", "--boards", str(boards))
    assert verified.returncode == 0 and "1 entries verified" in verified.stderr, verified.stderr
    refused = cli(
        "submit", str(run_dir), "--name", "sac", "--agent", "sac", "--board", "smoke-other", "--boards", str(boards)
    )
    assert refused.returncode == 2 and "nchain runs another protocol in the 'smoke-other' suite" in refused.stderr
    (boards / "smoke-other").mkdir(exist_ok=True)
    for name in ("sac.json", "sac.policies.npz"):
        shutil.copy(boards / "smoke-twin" / name, boards / "smoke-other" / name)
    moved = cli("leaderboard", "verify", "smoke-other", "--boards", str(boards))
    assert (
        moved.returncode == 1
        and "it is an entry of suite 'smoke', not 'smoke-other' (nchain runs another" in moved.stderr
    )


def test_a_real_entry_relabelled_as_another_agent_cannot_enter_the_claims(boards, monkeypatch):
    """SAC's entry and policies copied as CLAC's (agent clac, CLAC's config, a newer date): it verifies (its
    policies give its numbers; the label is the submitter's word), but the claims refuse entries of different
    agents that carry the same policies, instead of choosing the copy and turning claim 3 "supported"."""
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    folder = boards / "smoke"
    entry = json.loads((folder / "sac.json").read_text())
    clac = json.loads((folder / "clac.json").read_text())
    entry["name"], entry["agent"] = "clac-b", clac["agent"]
    entry["submitted"] = "2027-01-01T00:00:00+00:00"
    entry["policies"]["file"] = "clac-b.policies.npz"
    (folder / "clac-b.json").write_text(json.dumps(entry))
    shutil.copy(folder / "sac.policies.npz", folder / "clac-b.policies.npz")
    checked = verification.verify(boards, "smoke", 1, 0)
    assert "clac-b" in checked.entries  # verify proves the numbers come from the policies, not whose they are
    (group,) = tables.paper_groups("smoke", checked.entries)
    assert "clac-b (clac) and sac (sac) carry the same policies" in group.label
    assert "pybullet/double_pendulum" not in group.by_domain and "nchain" not in group.by_domain
    claims_found = tables.board_claims("smoke", checked.entries)
    assert all(not found for _, found in claims_found)
    (folder / "clac-b.json").unlink()
    (group,) = tables.paper_groups("smoke", verification.verify(boards, "smoke", 1, 0).entries)
    assert group.by_domain["pybullet/double_pendulum"]["sac"].name == "sac"  # without the copy: compared again


def test_the_claims_pair_agents_only_within_one_training_run(boards, monkeypatch):
    """Seed k of every agent shares its initial weights and random streams within one run: an entry of another
    run is not compared with CLAC's, and the board says so."""
    monkeypatch.setattr(tables, "PAPER_SUITES", ("smoke",))
    path = boards / "smoke" / "sac.json"
    entry = json.loads(path.read_text())
    own = entry["run_hash"]
    entry["run_hash"] = "0123456789"
    path.write_text(json.dumps(entry))
    entries = verification.verify(boards, "smoke", 1, 0).entries
    groups = tables.paper_groups("smoke", entries)
    assert not groups or all("sac" not in g.by_domain.get("pybullet/double_pendulum", {}) for g in groups)
    path.write_text(json.dumps({**entry, "run_hash": own}))
    (group,) = tables.paper_groups("smoke", verification.verify(boards, "smoke", 1, 0).entries)
    assert "sac" in group.by_domain["pybullet/double_pendulum"]
    entry["training_run"] = own  # a re-evaluation names the run that trained its policies
    path.write_text(json.dumps(entry))
    (group,) = tables.paper_groups("smoke", verification.verify(boards, "smoke", 1, 0).entries)
    assert "sac" in group.by_domain["pybullet/double_pendulum"]


def test_non_finite_training_numbers_fail_verify(boards):
    path = boards / "smoke" / "clac.json"
    entry = json.loads(path.read_text())
    domain = next(iter(entry["training"]))
    quantity = next(iter(entry["training"][domain]))
    seed = next(iter(entry["training"][domain][quantity]))
    text = json.dumps(entry).replace(
        json.dumps({seed: entry["training"][domain][quantity][seed]})[1:-1], f'"{seed}": NaN', 1
    )
    path.write_text(text)
    result = cli("leaderboard", "verify", "smoke", "--boards", str(boards))
    said = " ".join(result.stderr.split())
    assert result.returncode == 1 and "its training summary holds non-finite numbers" in said, said


def test_markdown_links_and_images_in_entry_fields_render_as_text(boards):
    path = boards / "smoke" / "td3-example.json"
    entry = json.loads(path.read_text())
    entry["machine"] = "[click me](https://example.org) ![pixel](https://example.org/p.png)"
    path.write_text(json.dumps(entry))
    assert cli("leaderboard", "show", "smoke", "--boards", str(boards)).returncode == 0
    readme = (boards / "smoke" / "README.md").read_text()
    assert "\\[click me\\](https://example.org) \\!\\[pixel\\]" in readme
    assert "[click me](" not in readme.replace("\\[click me\\](", "") and "![pixel]" not in readme


@pytest.mark.parametrize("name", ["README.md", "index.html", "sac.json", "sac.policies.npz", "."])
def test_submit_and_show_never_write_through_a_link_in_a_board(boards, run_dir, tmp_path, name):
    """A link planted at each file the board commands write (and at the board folder itself): the command
    replaces the link or refuses, and the file it pointed at is as before."""
    outside = tmp_path / "outside"
    outside.mkdir()
    folder = boards / "smoke"
    if name == ".":
        shutil.move(str(folder), str(outside / "smoke"))
        folder.symlink_to(outside / "smoke")
    else:
        (outside / name).write_text("the user's file\n")
        (folder / name).unlink(missing_ok=True)
        (folder / name).symlink_to(outside / name)
    before = {p: p.read_bytes() for p in outside.rglob("*") if p.is_file()}
    for args in (
        ["submit", str(run_dir), "--name", "sac", "--agent", "sac", "--boards", str(boards), "--replace"],
        ["leaderboard", "show", "smoke", "--boards", str(boards)],
    ):
        result = cli(*args)
        assert "Traceback" not in result.stderr and result.returncode in (0, 1, 2), result.stderr
    assert {p: p.read_bytes() for p in outside.rglob("*") if p.is_file()} == before


def test_the_cpu_kind_names_its_vendor_and_a_level_alone_is_compared_as_made_elsewhere(tmp_path):
    """Seen on an AVX512 EPYC: mirl-fp32 of the paper board, made on an AVX512 Xeon, re-ran one pendulum episode
    1.4e-4 off (9,356.67 against 9,355.35) and, compared to the bit since both said "AVX512", was left out of
    the board. The kind now names the vendor; an entry that records the level alone is compared as made on
    another CPU (its differing episodes must print the same board), and one recording nothing, to the bit."""
    amd, intel, none = tmp_path / "amd", tmp_path / "intel", tmp_path / "none"
    amd.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC\n")
    intel.write_text("processor\t: 0\nvendor_id\t: GenuineIntel\n")
    none.write_text("processor\t: 0\n")
    level = policies.cpu_kind(str(none))
    assert policies.cpu_kind(str(amd)) == f"{level}/AuthenticAMD" and policies.cpu_kind(str(intel)).endswith(
        "/GenuineIntel"
    )
    assert policies.cpu_kind(str(tmp_path / "missing")) == level and "/" not in level
    for kind in (policies.cpu_kind(str(amd)), level, ""):
        assert schema.CPU_KIND.match(kind)  # what an entry may record
    assert not schema.CPU_KIND.match("AVX512/Genuine Intel") and not schema.CPU_KIND.match("AVX512//x")
    here = policies.cpu_kind(str(amd))
    assert verification.to_the_bit(here, here) and verification.to_the_bit("", here)
    assert not verification.to_the_bit("AVX512", "AVX512/AuthenticAMD")  # a level alone says no vendor
    assert not verification.to_the_bit("AVX512/GenuineIntel", "AVX512/AuthenticAMD")
    paper, _ = checks.read_board(Path(__file__).resolve().parents[2] / "leaderboards", "paper")
    assert paper["mirl-fp32"].cpu == "AVX512" and not verification.to_the_bit(
        paper["mirl-fp32"].cpu, policies.cpu_kind()
    )
