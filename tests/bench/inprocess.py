"""``bench`` commands run in the test's own process: for the many short calls (verify, show, submit,
refusals), where a fresh interpreter per call would cost seconds of imports each."""

import contextlib
import io
import subprocess
import sys


def cli(*args: str) -> subprocess.CompletedProcess:
    """``bench ARGS`` through ``bench.cli.main``, as the console script runs it; output captured."""
    from bench.cli import main

    out, err, argv = io.StringIO(), io.StringIO(), sys.argv
    sys.argv = ["bench", *args]
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            main()
        code = 0
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 1
    finally:
        sys.argv = argv
    return subprocess.CompletedProcess(["bench", *args], code, out.getvalue(), err.getvalue())
