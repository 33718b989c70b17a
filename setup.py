"""The one build step pyproject.toml cannot state: the committed leaderboards go into the wheel.

``leaderboards/<suite>/*.json|npz|md|html`` are data, not a package; they are copied to
``bench/leaderboards/<suite>/`` in the build, where ``bench.boards.schema.shipped_boards`` finds
them in an installed capbench. Everything else is configured in pyproject.toml.
"""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

BOARD_FILES = (".json", ".npz", ".md", ".html")  # .npz: the entries' policies


class BuildPyWithBoards(build_py):
    def run(self) -> None:
        super().run()
        for source in sorted(Path(__file__).parent.joinpath("leaderboards").glob("*/*")):
            if source.is_file() and not source.is_symlink() and source.suffix in BOARD_FILES:
                target = Path(self.build_lib, "bench", "leaderboards", source.parent.name, source.name)
                self.mkpath(str(target.parent))
                self.copy_file(str(source), str(target))


setup(cmdclass={"build_py": BuildPyWithBoards})
