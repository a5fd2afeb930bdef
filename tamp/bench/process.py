"""Running one benchmark job in a fresh Python process of its own.

Episodes need a process each: OMPL's RNG is process-wide and seeds once per process, so only a
fresh process makes a seed the same run everywhere. The job goes in pickled on stdin, the
record comes back pickled on stdout, and whatever the episode prints goes to stderr. A plain
``subprocess`` serves both the local pool (threads that each wait on one such process) and Dask
workers, which are daemonic and may not start ``multiprocessing`` children. A process that dies
takes no other job with it: its own job is recorded failed (:class:`EpisodeProcessDied`).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import subprocess
import sys
from typing import Any

from tamp.bench.runner import Job, run_job

#: The command of an episode's own process, after this Python. ``-P``: the working folder must
#: not shadow the installed ``tamp``.
CHILD_ARGS: tuple[str, ...] = ("-P", "-m", "tamp.bench.process")


class EpisodeProcessDied(RuntimeError):
    """An episode's own process ended without handing back a record (killed or crashed)."""


def run_in_subprocess(job: Job) -> dict[str, Any]:
    """Run ``job`` in a fresh Python process and return its record.

    Raises
    ------
    EpisodeProcessDied
        The process ended without a complete record; the message has its exit status and
        the last line it wrote on stderr.
    """
    proc = subprocess.run([sys.executable, *CHILD_ARGS], input=pickle.dumps(job),
                          capture_output=True, check=False)
    if proc.stdout:
        # A record written in full stands even if the process crashed afterwards (native
        # libraries sometimes do at exit).
        with contextlib.suppress(Exception):
            record = pickle.loads(proc.stdout)
            if isinstance(record, dict):
                return record
    code = proc.returncode
    status = f"signal {-code}" if code < 0 else f"exit code {code}"
    lines = proc.stderr.decode(errors="replace").strip().splitlines()
    raise EpisodeProcessDied(f"episode process ended with {status} and no record"
                             + (f": {lines[-1][:200]}" if lines else ""))


def _child_main() -> int:
    """Body of an episode's process: a pickled Job on stdin, its pickled record on stdout."""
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
