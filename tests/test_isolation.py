"""Tests keep their files to themselves: what libraries write to temporary and user folders stays in pytest's."""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import stable_baselines3 as sb3

import domains
from tests.conftest import HOME_FOLDERS


def test_temporary_files_of_a_test_and_its_subprocesses_land_in_its_own_folder(tmp_path_factory):
    base = tmp_path_factory.getbasetemp()
    assert Path(tempfile.gettempdir()).is_relative_to(base)
    child = subprocess.run(
        [sys.executable, "-c", "import tempfile; print(tempfile.gettempdir())"], capture_output=True, text=True
    )
    assert Path(child.stdout.strip()).is_relative_to(base)


def test_sb3s_logger_folder_goes_to_the_tests_folder_not_tmp():
    before = set(Path("/tmp").glob("SB3-*"))
    agent = sb3.SAC("MlpPolicy", domains.make("nchain", seed=0), seed=0, learning_starts=5, batch_size=8)
    agent.learn(10)  # SB3's own logger: configure() makes an SB3-<time> folder in the temporary folder
    assert list(Path(tempfile.gettempdir()).glob("SB3-*"))
    assert set(Path("/tmp").glob("SB3-*")) == before


def test_user_level_folders_point_into_a_folder_of_the_test_process():
    home = Path.home()
    for variable in HOME_FOLDERS:
        assert not Path(os.environ[variable]).is_relative_to(home), variable
