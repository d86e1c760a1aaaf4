"""Running the ``pegtube`` command in a test: in this process, or in a fresh one.

In this process (:func:`pegtube_cli`) the command runs through ``pegtube.cli.main`` with its
standard streams captured and its exit code as a user's shell would see it (argparse's exit 2
included); a traceback would fail the test as it would end the command. It saves a Python start
and the loading of the compiled kernels (1-3 s a command on 2 cores). A fresh process
(``fresh=True``) is for what only a process shows: the GL backend chosen before MuJoCo loads,
a command killed or interrupted, scheduling and start-up.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from collections.abc import Sequence


def pegtube_cli(*args: str, fresh: bool = False, timeout: float = 600.0,
                env: dict[str, str] | None = None, cwd: str | os.PathLike[str] | None = None,
                ) -> subprocess.CompletedProcess[str]:
    """``pegtube ARGS...``: its exit code, stdout and stderr (text)."""
    argv: Sequence[str] = [str(a) for a in args]
    if fresh or env is not None:
        return subprocess.run([sys.executable, "-m", "pegtube.cli", *argv], capture_output=True, text=True,
                              timeout=timeout, env=env, cwd=cwd)
    from pegtube.cli import main

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    sched = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(list(argv))
            except SystemExit as exc:  # argparse: --help, --version, a bad flag
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        os.chdir(here)
        changed = (os.sched_getscheduler(0), os.sched_getparam(0)) != sched
        if changed:  # a command that reached a robot link raised its loop's priority: not in a test worker
            os.sched_setscheduler(0, *sched)
    if changed:
        raise AssertionError(f"pegtube {' '.join(argv)} changed the test process's scheduling: run it with "
                             "fresh=True")
    return subprocess.CompletedProcess(["pegtube", *argv], code, out.getvalue(), err.getvalue())
