"""Running one benchmark job in a fresh Python process of its own.

Episodes need a process each: OMPL's RNG is process-wide and seeds once per process, so only a
fresh process makes a seed the same run everywhere. The job goes in pickled on stdin, the
record comes back pickled on stdout, and whatever the episode prints goes to stderr. A plain
``subprocess`` serves both the local pool (threads that each wait on one such process) and Dask
workers, which are daemonic and may not start ``multiprocessing`` children. A process that dies
takes no other job with it: its own job is recorded failed (:class:`EpisodeProcessDied`).

Lifetime: an episode process runs in a session of its own, so a Ctrl-C at the terminal reaches
only the bench, which decides (:class:`tamp.bench.job.Stop`): the first lets running
episodes finish, the second ends them. And it dies with the process that started it, even one
killed by SIGKILL: on Linux through ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, elsewhere through a
thread that watches the parent's pid (:func:`die_with_parent`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from typing import Any

from tamp.bench.job import Job, NotRun, Stop, run_job

#: Environment variable that hands an episode process its parent's pid.
PARENT_ENV = "TAMP_EPISODE_PARENT"
#: How often a waiting thread looks at the stop flags (s).
_POLL_S = 0.2

#: The command of an episode's own process, after this Python. ``-P``: the working folder must
#: not shadow the installed ``tamp``.
CHILD_ARGS: tuple[str, ...] = ("-P", "-m", "tamp.bench.process")


class EpisodeProcessDied(RuntimeError):
    """An episode's own process ended without handing back a record (killed or crashed)."""


def run_in_subprocess(job: Job, stop: Stop | None = None) -> dict[str, Any]:
    """Run ``job`` in a fresh Python process and return its record.

    Parameters
    ----------
    job : Job
    stop : Stop, optional
        Once ``stop.launching`` is set no process is started; once ``stop.ending`` is set a
        running one is killed. Either way :class:`~tamp.bench.job.NotRun` is raised: the
        job is not recorded and a resume runs it.

    Raises
    ------
    EpisodeProcessDied
        The process ended without a complete record; the message has its exit status and
        the last line it wrote on stderr.
    NotRun
        The batch is stopping.
    """
    if stop is not None and stop.launching.is_set():
        raise NotRun(job.key)
    env = {**os.environ, PARENT_ENV: str(os.getpid())}
    proc = subprocess.Popen([sys.executable, *CHILD_ARGS], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            start_new_session=True)
    payload: bytes | None = pickle.dumps(job)
    while True:
        try:
            out, err = proc.communicate(payload, timeout=_POLL_S)
            break
        except subprocess.TimeoutExpired:
            payload = None  # communicate() keeps what it has already sent
            if stop is not None and stop.ending.is_set():
                proc.kill()
                proc.communicate()
                raise NotRun(job.key) from None
    if out:
        # A record written in full stands even if the process crashed afterwards (native
        # libraries sometimes do at exit).
        with contextlib.suppress(Exception):
            record = pickle.loads(out)
            if isinstance(record, dict):
                return record
    code = proc.returncode
    status = f"signal {-code}" if code < 0 else f"exit code {code}"
    lines = err.decode(errors="replace").strip().splitlines()
    raise EpisodeProcessDied(f"episode process ended with {status} and no record"
                             + (f": {lines[-1][:200]}" if lines else ""))


def die_with_parent(parent_pid: int | None) -> None:
    """Make this process end when ``parent_pid`` (its parent) does, however that ends.

    Linux: the kernel sends SIGKILL when the parent thread exits (``PR_SET_PDEATHSIG``).
    Elsewhere, or if ``prctl`` is unavailable, a daemon thread checks once a second whether
    the process was re-parented. Either way a parent already gone means exit now.
    """
    if parent_pid is None:
        return
    armed = False
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            pr_set_pdeathsig = 1
            armed = libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0) == 0
    if os.getppid() != parent_pid:  # it died before the kernel was told to watch it
        os._exit(1)
    if not armed:
        def watch() -> None:
            while os.getppid() == parent_pid:
                time.sleep(1.0)
            os._exit(1)

        threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _child_main() -> int:
    """Body of an episode's process: a pickled Job on stdin, its pickled record on stdout."""
    parent = os.environ.get(PARENT_ENV)
    die_with_parent(int(parent) if parent and parent.isdigit() else None)
    job = pickle.load(sys.stdin.buffer)
    result = os.fdopen(os.dup(1), "wb")
    # Whatever the episode prints (native code included) goes to stderr, never into the record.
    os.dup2(2, 1)
    record = run_job(job)
    pickle.dump(record, result)
    result.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(_child_main())
