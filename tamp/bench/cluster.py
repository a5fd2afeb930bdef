"""Benchmark jobs on a Dask ``distributed`` cluster (``tamp bench --cluster ADDRESS``).

:class:`DaskBackend` is a :class:`~tamp.bench.runner.Backend`: it only submits the jobs and
yields ``(job, record or exception)`` as they finish, so skipping, appending, the progress bar
and failed records are exactly those of a local batch. ``distributed`` is imported only when a
backend connects, so ``tamp`` without ``--cluster`` never pays for it; Dask is the ``cluster``
extra (``pip install 'vfh-tamp[cluster]'``), and without it ``--cluster`` is a one-line
:class:`ClusterError` saying so.

How a job runs on a worker (:func:`run_on_worker`):

- ``planar``: in the worker process itself; a plan takes milliseconds, a process would cost
  far more than the job.
- ``kinematic`` / ``physics``: in a fresh Python process of its own
  (:func:`tamp.bench.process.run_in_subprocess`), exactly as on the local pool.

What becomes of failures:

- the job raises: :func:`~tamp.bench.job.run_job` records it, as locally;
- the episode's process dies: :class:`~tamp.bench.process.EpisodeProcessDied`, recorded as
  a failed episode;
- the worker dies: the scheduler retries the task elsewhere up to
  ``distributed.scheduler.allowed-failures`` times (3 by default), then ``KilledWorker``,
  recorded as a failed episode;
- the scheduler is lost (or the tasks are cancelled): that says nothing about the episodes, so
  :class:`ClusterError` ends the batch instead; what finished is in the JSONL and a rerun
  resumes.

Unless ``verbose``, connecting silences ``distributed``'s loggers and warnings in this process:
every failure that matters reaches the user as a record or a :class:`ClusterError`.
"""

from __future__ import annotations

import contextlib
import logging
import warnings
from collections.abc import Callable, Generator, Sequence
from concurrent.futures import CancelledError
from typing import Any

from tamp.bench.job import Job, Stop, run_job, versions
from tamp.bench.process import run_in_subprocess
from tamp.bench.runner import Backend, Outcome

log = logging.getLogger(__name__)

#: Seconds to wait for the scheduler before giving up (a reachable one answers in ms).
CONNECT_TIMEOUT_S = 5.0
#: Loggers ``distributed`` configures (or talks through), muted unless verbose.
_DASK_LOGGERS = ("distributed", "distributed.client", "distributed.gc", "tornado",
                 "tornado.application", "bokeh", "asyncio")


class ClusterError(RuntimeError):
    """The cluster cannot be used (unreachable, or lost mid-batch). One line, fit for a user."""


def run_on_worker(job: Job) -> dict[str, Any]:
    """The Dask task: one job's record (planar here, episodes in a process of their own)."""
    if job.mode == "planar":
        return run_job(job, quiet=False)
    return run_in_subprocess(job)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


#: What ``--cluster`` says when Dask is not installed (it is the ``cluster`` extra).
MISSING_DASK = ("--cluster needs Dask, which is not installed: pip install 'vfh-tamp[cluster]'")


def _import_distributed(verbose: bool) -> Any:
    try:
        import distributed  # configures its own loggers on import, so mute them afterwards
    except ImportError:
        raise ClusterError(MISSING_DASK) from None

    if not verbose:
        for name in _DASK_LOGGERS:
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        warnings.filterwarnings("ignore", module=r"(distributed|dask)(\.|$)")
    return distributed


class DaskBackend(Backend):
    """Run jobs on the Dask scheduler at ``address``; use it as ``with backend: ...``.

    Parameters
    ----------
    address : str
        Scheduler address, e.g. ``tcp://127.0.0.1:8786``.
    connect_timeout_s : float
        How long entering waits for the scheduler before raising :class:`ClusterError`.
    verbose : bool
        Leave ``distributed``'s logging and warnings as they are (``tamp --verbose``).
    task : callable
        What runs a job on a worker and returns its record (:func:`run_on_worker`). It must be
        importable (or picklable by value) on the workers.
    """

    def __init__(self, address: str, *, connect_timeout_s: float = CONNECT_TIMEOUT_S,
                 verbose: bool = False,
                 task: Callable[[Job], dict[str, Any]] = run_on_worker) -> None:
        self.address = address.strip()
        self.connect_timeout_s = connect_timeout_s
        self.verbose = verbose
        self.task = task
        self._client: Any = None

    def __enter__(self) -> DaskBackend:
        if not self.address:
            # distributed.Client("") would start a local cluster of its own instead.
            raise ClusterError("--cluster needs a scheduler address, e.g. tcp://HOST:8786")
        distributed = _import_distributed(self.verbose)
        try:
            # Checked first: a Client that fails on a malformed address leaves a half-started
            # one behind, whose finalizer later prints a traceback.
            distributed.comm.resolve_address(self.address)
            self._client = distributed.Client(self.address, timeout=self.connect_timeout_s,
                                              set_as_default=False)
        except Exception as exc:  # noqa: BLE001 - any failure here means: no usable scheduler
            raise ClusterError(f"cannot reach a Dask scheduler at {self.address}: "
                               f"{_first_line(exc)}") from None
        try:
            self._check_workers()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _check_workers(self) -> None:
        # Workers without tamp would turn every job into a failed record that a rerun then
        # skips; the workers present now are asked up front instead.
        try:
            found = self._client.run(versions)
        except Exception as exc:  # noqa: BLE001 - the workers cannot run tamp at all
            raise ClusterError(f"the workers of {self.address} cannot run tamp jobs "
                               f"({_first_line(exc)}); install vfh-tamp on every worker"
                               ) from None
        if not found:
            log.warning("the scheduler at %s has no workers yet: episodes wait for one",
                        self.address)
        here = versions()
        differ = sorted({f"{name} {theirs[name]} (here {mine})" for theirs in found.values()
                         for name, mine in here.items() if theirs.get(name) != mine})
        if differ:
            log.warning("workers of %s run other package versions: %s; each record carries "
                        "its worker's versions", self.address, ", ".join(differ))

    def __exit__(self, *exc_info: object) -> None:
        client, self._client = self._client, None
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=self.connect_timeout_s)

    def run(self, jobs: Sequence[Job], stop: Stop | None = None
            ) -> Generator[Outcome, None, None]:
        """Submit every job; once ``stop.launching`` is set, cancel what has not finished."""
        if self._client is None:
            raise RuntimeError("DaskBackend.run needs the backend entered (`with backend:`)")
        if not jobs:
            return
        from distributed import as_completed

        futures = self._client.map(self.task, list(jobs), pure=False)
        pending = dict(zip(futures, jobs, strict=True))
        try:
            for future in as_completed(futures, loop=self._client.loop):
                job = pending.pop(future)
                outcome: dict[str, Any] | BaseException
                try:
                    outcome = future.result()
                except CancelledError as exc:
                    reason = getattr(exc, "reason", "cancelled")
                    raise ClusterError(f"lost the jobs on {self.address} ({reason}); "
                                       f"{len(pending) + 1} episodes not recorded: rerun to "
                                       "resume") from None
                except Exception as exc:  # noqa: BLE001 - KilledWorker etc.: a failed record
                    outcome = exc
                future.release()
                yield job, outcome
                if stop is not None and stop.launching.is_set():
                    return  # the finally clause cancels the rest
        finally:
            if pending:
                with contextlib.suppress(Exception):
                    self._client.cancel(list(pending))

