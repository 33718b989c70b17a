"""The Python API: ``bench.run_suite`` and ``bench.report``, what ``bench run`` and ``bench report --json`` do."""

import pytest

import bench


@pytest.mark.slow
def test_run_suite_trains_resumes_and_report_returns_the_scores(tmp_path):
    summary = bench.run_suite("smoke", domains=["nchain"], agents=["sac"], seeds=1, out=tmp_path, workers=1)
    assert summary.done == ["nchain-sac-s0"] and not summary.failed
    assert (summary.run_dir / "report.md").is_file() and summary.run_dir.parent == tmp_path
    scores = bench.report(summary.run_dir)["scores"]
    assert set(scores) == {"deterministic", "stochastic"}
    assert list(scores["deterministic"]["nchain"]["sac"]) == ["train", "random", "extreme"]
    again = bench.run_suite("smoke", domains=["nchain"], agents=["sac"], seeds=1, out=tmp_path, workers=1)
    assert again.done == [] and again.skipped == ["nchain-sac-s0"] and again.run_dir == summary.run_dir


def test_a_bad_option_raises_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="unknown suite 'papre'"):
        bench.run_suite("papre", out=tmp_path)
    with pytest.raises(ValueError, match="--eval-episodes must be between 1"):
        bench.run_suite("smoke", eval_episodes=0, out=tmp_path)
    assert list(tmp_path.iterdir()) == []
