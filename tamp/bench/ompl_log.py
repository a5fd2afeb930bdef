"""OMPL's benchmark log format, written from the motion benchmark's queries.

OMPL's ``Benchmark::saveResultsToStream`` writes these logs, and ``ompl_benchmark_statistics``
(shipped with the ``ompl`` wheel, ``ompl.tools.readBenchmarkLog``) turns any number of them
into the SQLite database that Planner Arena (``plannerarena``) and ``ompl-benchmark-plotter``
read. One log holds one experiment; ``scripts/bench_motion.py --ompl-log DIR`` writes one per
query set and planner, all of a query set under the same experiment name, so the database
compares the planners on each query set.

The grammar, as the parser reads it (one item a line)::

    OMPL version <version>
    Experiment <name without spaces>
    <k> experiment properties            then k lines "<name> <TYPE> = <number>"
    Running on <host>
    Starting at <date>
    <<<|  <setup, several lines>  |>>>
    <<<|  <cpu info, several lines>  |>>>
    <seed> is the random seed
    <float> seconds per run
    <float> MB per run
    <int> runs per planner
    <float> seconds spent to collect the data
    1 enum type
    status|<value 0>|<value 1>|...
    1 planners
    <planner name>
    <k> common properties                then k lines "<name> = <value>"
    <k> properties for each run          then k lines "<name> <TYPE>"
    <n> runs                             then n lines "<value>; <value>; ... "
    .

``TYPE`` is ``BOOLEAN``, ``INTEGER``, ``REAL`` or ``ENUM`` (an index into the enum line of the
same name); a missing value is an empty field. The run properties are OMPL's own where they
mean the same (``time``, ``solved``, ``status``, ``correct solution``, ``solution length``,
``solution segments``) plus ``collision checks`` and ``path duration`` (toppra, s).

Nothing here imports OMPL; the caller passes OMPL's status names
(:func:`tamp.motion.ompl_adapter.planner_status_names`).
"""

from __future__ import annotations

import math
import os
import platform
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

__all__ = ["Experiment", "Run", "STATUS_OF_REASON", "log_text", "write_log"]

#: OMPL planner status (``ompl::base::PlannerStatus::StatusType``, its value) that each
#: adapter reason reports. ``no_solution`` (the planner stopped early) and ``invalid_path``
#: (the fine re-check rejected every path) are both ``ABORT``: no solution for a reason other
#: than the budget. (OMPL 2.0.1's ``asString`` names ``ABORT`` "Unknown status", and so does
#: its own benchmark log.)
STATUS_OF_REASON: Mapping[str, int] = {
    "ok": 6,  # EXACT_SOLUTION
    "start_invalid": 1,  # INVALID_START
    "goal_invalid": 2,  # INVALID_GOAL
    "timeout": 4,  # TIMEOUT
    "no_solution": 8,  # ABORT
    "invalid_path": 8,  # ABORT
    "bad_input": 0,  # UNKNOWN
}

_TOKEN = re.compile(r"\S+")
# Parameter names become SQL column names of the database as they are.
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*")


@dataclass(frozen=True)
class Run:
    """One query of one planner.

    Attributes
    ----------
    time_s : float
        Wall time of the whole adapter call (s).
    reason : str
        The adapter's reason (:data:`tamp.motion.ompl_adapter.REASONS`).
    checks : int
        Validity checks of the call.
    length : float | None
        Joint-space length of the path (rad, Euclidean); ``None`` without a path.
    segments : int | None
        Straight segments of the path.
    duration_s : float | None
        Time-parameterised duration of the path (s).
    """

    time_s: float
    reason: str
    checks: int
    length: float | None = None
    segments: int | None = None
    duration_s: float | None = None


@dataclass(frozen=True)
class Experiment:
    """One experiment: one planner on one query set.

    Attributes
    ----------
    name : str
        Experiment (problem) name, no whitespace; planners compared on the same queries share
        it.
    planner : str
        Planner name as OMPL writes it (``geometric_RRT``); Planner Arena drops the prefix.
    runs : tuple[Run, ...]
    seed : int
        OMPL's seed.
    setup : str
        Free text describing the problem and the adapter's pipeline (several lines).
    settings : Mapping[str, str]
        The planner configuration ("common properties"): name -> value.
    parameters : Mapping[str, float]
        Numeric experiment parameters, by identifier-like names (Planner Arena offers a
        filter per parameter).
    time_limit_s : float
        Wall-clock budget per run (s); ``inf`` when runs stop on a count of checks.
    total_s : float
        Wall time spent on all runs (s).
    version : str
        OMPL's version.
    started : datetime
    """

    name: str
    planner: str
    runs: tuple[Run, ...]
    seed: int
    setup: str
    settings: Mapping[str, str] = field(default_factory=dict)
    parameters: Mapping[str, float] = field(default_factory=dict)
    time_limit_s: float = math.inf
    total_s: float = 0.0
    version: str = "0.0.0"
    started: datetime = field(default_factory=lambda: datetime.now(UTC))

    def __post_init__(self) -> None:
        for what, value in (("name", self.name), ("planner", self.planner),
                            ("version", self.version)):
            if _TOKEN.fullmatch(value) is None:
                raise ValueError(f"experiment {what} must be one word, got {value!r}")
        for name in self.parameters:
            if _NAME.fullmatch(name) is None:
                raise ValueError(f"parameter name {name!r}: a letter, then letters, digits "
                                 "and underscores")
        unknown = {r.reason for r in self.runs} - set(STATUS_OF_REASON)
        if unknown:
            raise ValueError(f"unknown adapter reasons {sorted(unknown)}")


#: The run properties, in the order written: (name, type).
_PROPERTIES = (("time", "REAL"), ("solved", "BOOLEAN"), ("status", "ENUM"),
               ("correct solution", "BOOLEAN"), ("collision checks", "INTEGER"),
               ("solution length", "REAL"), ("solution segments", "INTEGER"),
               ("path duration", "REAL"))


def _number(value: float | int | bool | None) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    return repr(value) if isinstance(value, float) else str(value)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _run_values(run: Run, statuses: Sequence[str]) -> tuple[str, ...]:
    solved = run.reason == "ok"
    # correct: the path passed the fine re-check; only a searched path can fail it
    correct = True if solved else (False if run.reason == "invalid_path" else None)
    return (_number(run.time_s), _number(solved),
            str(STATUS_OF_REASON[run.reason]), _number(correct),
            _number(run.checks), _number(run.length), _number(run.segments),
            _number(run.duration_s))


def _multiline(text: str) -> str:
    body = text if text.endswith("\n") else text + "\n"
    if "|>>>" in body:
        raise ValueError("a multi-line value may not contain '|>>>'")
    return f"<<<|\n{body}|>>>\n"


def log_text(experiment: Experiment, statuses: Sequence[str]) -> str:
    """The log of ``experiment`` as text.

    Parameters
    ----------
    experiment : Experiment
    statuses : sequence of str
        OMPL's planner status names in enum order
        (:func:`tamp.motion.ompl_adapter.planner_status_names`), one for every value of
        :data:`STATUS_OF_REASON`.
    """
    if len(statuses) <= max(STATUS_OF_REASON.values()):
        raise ValueError(f"{len(statuses)} OMPL status names: too few for the status enum")
    e = experiment
    cpu = f"{platform.machine() or 'unknown'}, {os.cpu_count() or 0} logical cores"
    lines = [f"OMPL version {e.version}", f"Experiment {e.name}",
             f"{len(e.parameters)} experiment properties"]
    lines += [f"{name} REAL = {_number(float(value))}" for name, value in e.parameters.items()]
    lines += [f"Running on {_one_line(platform.node()).replace(' ', '_') or 'UNKNOWN'}",
              f"Starting at {e.started.strftime('%Y-%m-%d %H:%M:%S')}"]
    text = "\n".join(lines) + "\n" + _multiline(e.setup) + _multiline(cpu)
    lines = [f"{e.seed} is the random seed", f"{_number(float(e.time_limit_s))} seconds per run",
             "inf MB per run", f"{len(e.runs)} runs per planner",
             f"{_number(float(e.total_s))} seconds spent to collect the data",
             "1 enum type", "|".join(["status", *statuses]), "1 planners", e.planner,
             f"{len(e.settings)} common properties"]
    lines += [f"{_one_line(k)} = {_one_line(v)}" for k, v in e.settings.items()]
    lines += [f"{len(_PROPERTIES)} properties for each run"]
    lines += [f"{name} {kind}" for name, kind in _PROPERTIES]
    lines += [f"{len(e.runs)} runs"]
    lines += ["".join(f"{v}; " for v in _run_values(run, statuses)) for run in e.runs]
    lines += ["."]
    return text + "\n".join(lines) + "\n"


def write_log(path: str | Path, experiment: Experiment, statuses: Sequence[str]) -> Path:
    """Write ``experiment`` as an OMPL benchmark log at ``path`` (folders created); return it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(log_text(experiment, statuses))
    return path
