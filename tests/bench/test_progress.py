"""Progress inside a unit: a background run's log says where each unit is; a terminal shows a line per unit."""

import io
import os
import subprocess
import sys

import pytest
from rich.console import Console

from bench.run import runner
from bench.worker import progress

BENCH = [sys.executable, "-c", "from bench.cli import main; main()"]


@pytest.mark.slow
def test_a_background_runs_log_says_where_each_unit_is_in_training_and_evaluation(tmp_path):
    """stderr is a file here, as for `nohup bench run ... > log`: the worker's lines name the unit, the stage, the
    count done of its total, the rate and the time left; nothing of it stays in the run directory."""
    args = ["run", "--suite", "smoke", "--domains", "pybullet/double_pendulum", "--agents", "sac", "--seeds", "1"]
    env = {**os.environ, "CAPBENCH_LOG_EVERY_S": "0"}  # a line at every report (the default: one a minute)
    result = subprocess.run([*BENCH, *args, "--out", str(tmp_path)], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr
    unit = "pybullet-double-pendulum-sac-pop-s0-0"
    training = [line for line in result.stderr.splitlines() if f"{unit}: training: " in line]
    assert len(training) > 10 and all("/200 steps" in line for line in training)
    assert any("/s, about " in line and " left" in line for line in training)
    assert f"{unit}: evaluating: 12/12 episodes" in result.stderr  # 2 draws x 3 splits x 2 modes, one member
    (run_dir,) = tmp_path.iterdir()
    assert not (run_dir / progress.FOLDER).exists()


def test_the_terminal_shows_a_line_per_running_unit_from_its_workers_reports(tmp_path):
    bar = runner._progress(Console(file=io.StringIO(), force_terminal=True, width=160), show=True)
    shown: dict = {}
    with progress.stage(tmp_path, "nchain-sac-pop-s0-1", "evaluating", 600, "episodes") as reporter:
        reporter.at(150)  # the first report is written at once
        runner._show_units(bar, shown, tmp_path)
        (task,) = bar.tasks
        assert "nchain-sac-pop-s0-1 evaluating" in task.description
        assert (task.completed, task.total) == (150, 600) and task.fields["rate"].endswith(" episodes/s")
    runner._show_units(bar, shown, tmp_path)  # the stage ended: its file went, and so does its line
    assert bar.tasks == [] and shown == {}


def test_a_report_without_a_stage_is_ignored_and_a_damaged_file_is_skipped(tmp_path):
    progress.advance(5)  # verify's and the tests' evaluations report with no stage open: nothing happens
    (tmp_path / progress.FOLDER).mkdir()
    (tmp_path / progress.FOLDER / "half.json").write_text('{"unit": "x", "pha')
    assert progress.read(tmp_path) == {}
    snapshot = {"unit": "u", "phase": "training", "done": 30, "total": 100, "what": "steps", "rate": 0.5}
    assert progress.describe(snapshot) == "training: 30/100 steps, 0.5/s, about 2 min left"
