"""Run a script or a snippet in a fresh process whose heavy imports are already made.

Starting a fresh Python that imports numpy, scipy, python-control, FMPy, pythonfmu, matplotlib and
smartbeam costs about 2.5 s here; the hostile-case table and the documentation's snippets each need
a fresh process (a crash must not take pytest with it; a snippet must not see another's state), and
paid it some forty times. :func:`run` forks each from a *forkserver*: a separate Python process,
started once per test process, that made those imports and nothing else (it never loads an FMU), so
a child is a fresh interpreter that has just imported them -- the import order the FMUs need
(``smartbeam.cosim.master``'s note). The child runs with its own working folder, argv and
environment variables; its stdout and stderr (file descriptors 1 and 2, so the FMUs' C-level output
too) go to files, and its exit code is the script's (``SystemExit``), 1 for an uncaught exception
(printed to its stderr), or minus the signal that killed it. Before it leaves (with ``os._exit``, as
multiprocessing's children do) it runs the atexit handlers and a garbage collection, as an
interpreter's exit does first, so that a heap an FMU corrupted still shows as a crash.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

PRELOAD = ["numpy", "scipy.linalg", "scipy.signal", "scipy.ndimage", "control", "pythonfmu", "fmpy", "fmpy.fmi2",
           "fmpy.ssp.simulation", "matplotlib", "matplotlib.figure", "smartbeam.cosim.master",
           "smartbeam.export.pythonfmus", "smartbeam.studies.report"]

_CTX = None


def _context():
    global _CTX
    if _CTX is None:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        _CTX = ctx
    return _CTX


@dataclass
class Completed:
    """What a fresh run gave (as :class:`subprocess.CompletedProcess`)."""

    returncode: int
    stdout: str
    stderr: str


def _child(kind: str, what: str, argv: list[str], cwd: str, env: dict, out: str, err: str) -> None:
    os.chdir(cwd)
    os.environ.clear()
    os.environ.update(env)
    fd_out, fd_err = os.open(out, os.O_WRONLY | os.O_TRUNC), os.open(err, os.O_WRONLY | os.O_TRUNC)
    os.dup2(fd_out, 1)
    os.dup2(fd_err, 2)
    code = 0
    try:
        sys.argv = [what, *argv]
        if kind == "script":
            import runpy

            sys.path.insert(0, str(Path(what).parent))
            runpy.run_path(what, run_name="__main__")
        else:
            exec(compile(what, "<snippet>", "exec"), {"__name__": "__main__"})
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if exc.code is not None and not isinstance(exc.code, int):
            print(exc.code, file=sys.stderr)
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    try:  # what an interpreter's exit does first: a heap an FMU corrupted shows here, as at a real exit
        import atexit
        import gc

        atexit._run_exitfuncs()
        gc.collect()
    except BaseException:
        import traceback

        traceback.print_exc()
        code = code or 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def run(kind: str, what: str, argv: list[str] | None = None, cwd: str | Path | None = None,
        env: dict | None = None, timeout: float = 300) -> Completed:
    """Run the script at path ``what`` (``kind="script"``) or the code ``what`` (``kind="code"``) fresh.

    Raises ``TimeoutError`` (after killing the child) if it runs longer than ``timeout`` seconds.
    """
    with tempfile.TemporaryDirectory(prefix="smartbeam_fresh_") as tmp:
        out, err = os.path.join(tmp, "stdout"), os.path.join(tmp, "stderr")
        for path in (out, err):
            open(path, "w").close()
        p = _context().Process(target=_child, args=(kind, str(what), list(argv or []), str(cwd or tmp),
                                                    dict(os.environ if env is None else env), out, err))
        p.start()
        p.join(timeout)
        if p.is_alive():
            p.kill()
            p.join()
            raise TimeoutError(f"{what!r} ran longer than {timeout} s")
        with open(out, encoding="utf-8", errors="replace") as f_out, \
                open(err, encoding="utf-8", errors="replace") as f_err:
            return Completed(p.exitcode if p.exitcode is not None else -1, f_out.read(), f_err.read())
