"""The ``tamp`` command line.

Every user error (a bad scene, an unknown method, an impossible request) ends as one line on
stderr and exit code 2, never a traceback; ``--verbose`` turns library logging on.
"""

from __future__ import annotations

import functools
import json
import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click
from click.core import ParameterSource

from tamp.paths import DEFAULT_SCENE
from tamp.scene import Scene, SceneError
from tamp.task.methods import METHODS, plan

log = logging.getLogger("tamp")

EXIT_USER_ERROR = 2


class UserError(click.ClickException):
    """An error caused by the input, shown as ``tamp: <message>`` with exit code 2."""

    exit_code = EXIT_USER_ERROR

    def show(self, file: Any = None) -> None:
        click.echo(f"tamp: {self.format_message()}", err=True)


def user_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn the library's input errors into :class:`UserError`."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except (SceneError, ValueError, KeyError, FileNotFoundError) as exc:
            message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
            raise UserError(str(message)) from None

    return wrapper


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--verbose", "-v", is_flag=True, help="Show library logs and simulator/OMPL output.")
@click.version_option(package_name="vfh-tamp")
@click.pass_context
def main(ctx: click.Context, verbose: bool) -> None:
    """vfh-tamp: grasp a target in clutter with the modified VFH+ planner."""
    ctx.ensure_object(dict)
    ctx.obj["verbose"] = verbose
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    if verbose:
        from tamp.motion.ompl_adapter import set_verbose
        from tamp.sim.quiet import show_native_output

        set_verbose(True)
        show_native_output(True)


@main.command()
@click.option("--n", "n", type=click.IntRange(1), required=True, help="Number of objects.")
@click.option("--seed", type=int, required=True, help="Random seed.")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the scene here instead of stdout.")
@click.option("--target", "target_rule", type=click.Choice(["blocked", "deepest", "random"]),
              default="blocked", show_default=True, help="How the target is drawn.")
@user_errors
def gen(n: int, seed: int, output: Path | None, target_rule: str) -> None:
    """Generate a random scene with the paper's distribution."""
    from tamp.generator import GeneratorOptions, generate

    scene = generate(GeneratorOptions(n=n, target_rule=target_rule), seed)
    if output is None:
        click.echo(scene.to_json(), nl=False)
    else:
        scene.save(output)
        click.echo(f"wrote {output} ({n} objects, target {scene.target})", err=True)


@main.command("plan")
@click.argument("scenes", nargs=-1, required=True,
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--method", type=click.Choice(list(METHODS)), default="vfh", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="One JSON object per scene per line.")
def plan_cmd(scenes: tuple[Path, ...], method: str, as_json: bool) -> None:
    """Plan which obstacles to relocate, in which order, for each SCENE."""
    failed = 0
    for path in scenes:
        try:
            scene = Scene.load(path)
        except SceneError as exc:
            click.echo(f"tamp: {exc}", err=True)
            failed += 1
            continue
        result = plan(scene, method)
        if as_json:
            click.echo(json.dumps(result.to_json_dict(str(path))))
        else:
            click.echo(_plan_table(str(path), result))
    if failed:
        sys.exit(EXIT_USER_ERROR)


def _plan_table(label: str, result: Any) -> str:
    lines = [f"{label}: method {result.method}, target {result.target}, "
             f"{result.planning_time_ms:.2f} ms"]
    if not result.feasible:
        lines.append(f"  infeasible: {result.reason}")
        return "\n".join(lines)
    lines.append(f"  {'#':>3}  {'object':<10} {'approach':>9} {'theta':>8}  {'for':<8} blockers")
    for k, d in enumerate(result.decisions, 1):
        lines.append(f"  {k:>3}  {d.object:<10} {d.approach_deg:8.1f}° {d.theta_deg:7.1f}°  "
                     f"{d.parent or '-':<8} {','.join(d.blockers) or '-'}"
                     + (f"  ({d.note})" if d.note else ""))
    lines.append(f"  relocations: {len(result.relocations)}")
    return "\n".join(lines)


@main.command()
@click.argument("scene_path", metavar="SCENE", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--method", type=click.Choice(list(METHODS)), default="vfh", show_default=True)
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
              required=True, help="Figure file (.png or .svg).")
@user_errors
def show(scene_path: Path, method: str, output: Path) -> None:
    """Draw SCENE top-down with the chosen plan and the target's histogram."""
    from tamp.viz.topdown import draw_plan

    scene = Scene.load(scene_path)
    result = plan(scene, method)
    draw_plan(scene, result, output, title=f"{scene.name} ({method})")
    click.echo(f"wrote {output}")


def _episode_options(method: str, planner: str | None, seed: int, kinematic: bool,
                     time_limit: float | None, budget: str) -> Any:
    from dataclasses import replace

    from tamp.executor.episode import EpisodeOptions
    from tamp.executor.motions import ARM_MOTION, MotionSettings

    motion = replace(ARM_MOTION, planner=planner or ARM_MOTION.planner, budget=budget,
                     time_limit_s=time_limit or ARM_MOTION.time_limit_s)
    return EpisodeOptions(method=method, seed=seed, physics=not kinematic,
                          motion=MotionSettings(motion=motion))


def _episode_summary(result: Any) -> str:
    lines = []
    for k, step in enumerate(result.steps, 1):
        what = "target" if step.is_target else f"-> {step.placed_in} " \
            f"({step.placed_at[0]:.2f}, {step.placed_at[1]:.2f})"
        lines.append(f"  step {k}: {step.object:<6} along {step.approach_deg:6.1f} deg  "
                     f"{what:<22} {step.duration_s:6.1f} s robot, {step.plan_time_s:5.2f} s "
                     f"planning" + (f", {len(step.recoveries)} recoveries"
                                    if step.recoveries else ""))
    status = "success" if result.success else f"FAILED ({result.failure_reason})"
    lines.append(f"{result.scene}: {status}; {len(result.relocations)} relocations "
                 f"{list(result.relocations)}, execution {result.execution_time_s:.1f} s "
                 f"(robot time), planning {result.planning_time_s:.1f} s (wall)")
    if result.events_applied:
        lines.append("  events: " + "; ".join(result.events_applied))
    lines.append("  disturbed: " + (", ".join(f"{d.object} ({d.moved_m * 100:.1f} cm, "
                                              f"{d.tilted_deg:.0f} deg)"
                                              for d in result.disturbed) or "none"))
    return "\n".join(lines)


_PLANNER_HELP = ("OMPL planner (rrt, rrtconnect, bitstar, aorrtc, prm, ...); default: the "
                 "motion layer's, rrt (fastest on scripts/bench_motion.py).")
_BUDGET_HELP = ("What stops an OMPL search: count = a fixed number of collision checks (the same "
                "seed gives the same episode on any machine, at any load); wall = wall-clock "
                "seconds (--time-limit).")


def _budget_option(fn: Callable[..., Any]) -> Callable[..., Any]:
    return click.option("--budget", type=click.Choice(["count", "wall"]), default="count",
                        show_default=True, help=_BUDGET_HELP)(fn)


@main.command()
@click.argument("path", metavar="SCENE_OR_SCENARIO",
                type=click.Path(dir_okay=False, path_type=Path))
@click.option("--method", type=click.Choice(list(METHODS)), default="vfh", show_default=True)
@click.option("--planner", default=None, help=_PLANNER_HELP)
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True)
@click.option("--kinematic", is_flag=True, help="Teleport along the paths: no physics.")
@_budget_option
@click.option("--time-limit", type=click.FloatRange(min=0.01),
              help="With --budget wall: OMPL budget per query (s, default 2); a failed query is "
                   "retried with 4x.")
@click.option("--gui", is_flag=True, help="Open the pybullet window (needs a display).")
@click.option("--record", type=click.Path(dir_okay=False, path_type=Path),
              help="Write a GIF of the episode.")
@click.option("--json", "as_json", is_flag=True, help="Print the episode result as JSON.")
@click.pass_context
@user_errors
def run(ctx: click.Context, path: Path, method: str, planner: str | None, seed: int,
        kinematic: bool, budget: str, time_limit: float | None, gui: bool, record: Path | None,
        as_json: bool) -> None:
    """Run one relocate-and-retrieve episode in the simulator."""
    from tamp.executor.episode import run_episode
    from tamp.scenario import Scenario
    from tamp.sim.camera import GifRecorder

    if time_limit is not None and budget != "wall":
        raise UserError("--time-limit is a wall-clock budget: it needs --budget wall")
    scenario = Scenario.load(path)
    options = _episode_options(method, planner, seed, kinematic, time_limit, budget)
    recorder = GifRecorder(record) if record is not None else None
    result = run_episode(scenario, options, on_frame=recorder, gui=gui, label=str(path))
    if as_json:
        click.echo(json.dumps(result.to_json_dict()))
    else:
        click.echo(_episode_summary(result))
    if recorder is not None:
        recorder.save()
        click.echo(f"gif: {record}", err=as_json)
    if not result.success:
        sys.exit(1)


@main.command()
@click.option("--method", type=click.Choice(list(METHODS)), default="vfh", show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("out/demo"), show_default=True)
@click.option("--kinematic", is_flag=True, help="Skip physics (faster).")
@click.option("--gui", is_flag=True, help="Open the pybullet window (needs a display).")
@_budget_option
@user_errors
def demo(method: str, out_dir: Path, kinematic: bool, gui: bool, budget: str) -> None:
    """Run the bundled 10-object scene end to end; write a GIF and a top-down figure."""
    from tamp.executor.episode import run_episode
    from tamp.sim.camera import GifRecorder
    from tamp.viz.topdown import draw_plan

    scene = Scene.load(DEFAULT_SCENE)
    out_dir.mkdir(parents=True, exist_ok=True)
    figure = out_dir / "plan.png"
    draw_plan(scene, plan(scene, method), figure, title=f"{scene.name} ({method})")
    click.echo(f"planning {DEFAULT_SCENE.name} with {method}, then executing it "
               f"({'kinematic' if kinematic else 'physics'})...")
    recorder = GifRecorder(out_dir / "episode.gif")
    result = run_episode(scene, _episode_options(method, None, 0, kinematic, None, budget),
                         on_frame=recorder, gui=gui, label=str(DEFAULT_SCENE))
    click.echo(_episode_summary(result))
    recorder.save()
    click.echo(f"figure: {figure}\ngif: {recorder.path}")
    if not result.success:
        sys.exit(1)


def _seeds(seeds: int | None, seed_range: str | None, default: int = 10) -> range:
    if seed_range is not None:
        try:
            first, last = (int(v) for v in seed_range.split(":"))
        except ValueError:
            raise UserError(f"--seed-range must look like A:B, got {seed_range!r}") from None
        if last <= first:
            raise UserError(f"--seed-range {seed_range}: B must be larger than A")
        return range(first, last)
    return range(seeds if seeds is not None else default)


def _bench_jobs(ctx: click.Context, n_values: tuple[int, ...], seeds: range,
                methods: tuple[str, ...], mode: str, scenes_dir: Path | None,
                budget: str = "count") -> list[Any]:
    """The jobs of a ``tamp bench`` call; every scene file is validated before any runs."""
    from tamp.bench.runner import Job, scene_files

    if scenes_dir is None:
        return [Job(n=n, seed=seed, method=m, mode=mode, budget=budget) for n in n_values
                for seed in seeds for m in methods]
    if ctx.get_parameter_source("n_values") is ParameterSource.COMMANDLINE:
        raise UserError("--n and --scenes exclude each other: a scene file fixes its N")
    return [Job.from_file(f, seed, m, mode, budget=budget) for f in scene_files(scenes_dir)
            for seed in seeds for m in methods]


class _ListOptions(click.Command):
    """A command whose list options take several values after one flag.

    ``--n 4 6 8`` means ``--n 4 --n 6 --n 8`` (the repeated form works too): the values run up
    to the next argument that starts with ``-``.
    """

    list_options: tuple[str, ...] = ("--n", "--methods")

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        expanded: list[str] = []
        flag: str | None = None
        for arg in args:
            if arg in self.list_options:
                flag, taken = arg, 0
                continue
            if flag is not None and not arg.startswith("-"):
                expanded += [flag, arg]
                taken += 1
                continue
            if flag is not None and taken == 0:
                expanded.append(flag)  # a flag without values: let click say so
            flag = None
            expanded.append(arg)
        if flag is not None and taken == 0:
            expanded.append(flag)
        return super().parse_args(ctx, expanded)


@main.command(cls=_ListOptions)
@click.option("--n", "n_values", type=click.IntRange(2), multiple=True,
              default=(4, 6, 8, 10), show_default=True,
              help="Object counts: --n 4 6 8 (or the flag repeated).")
@click.option("--scenes", "scenes_dir", type=click.Path(file_okay=False, path_type=Path),
              help="Run on every *.json scene in this folder (sorted) instead of generated "
                   "instances; the seeds then only seed the episodes (default: seed 0).")
@click.option("--seeds", type=click.IntRange(1),
              help="Seeds 0..K-1 per N or scene file (default 10; 1 with --scenes).")
@click.option("--seed-range", help="Seeds A..B-1 per N or scene file, as A:B.")
@click.option("--methods", "methods", type=click.Choice(list(METHODS)), multiple=True,
              default=("vfh", "baseline", "gaussian", "optimal"), show_default=True,
              help="Methods: --methods vfh baseline (or the flag repeated).")
@click.option("--mode", type=click.Choice(["planar", "kinematic", "physics"]),
              default="planar", show_default=True)
@_budget_option
@click.option("--workers", type=click.IntRange(1), default=2, show_default=True,
              help="Local worker processes (unused with --cluster).")
@click.option("--cluster", metavar="ADDRESS",
              help="Run the jobs on this Dask scheduler (e.g. tcp://HOST:8786) instead.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              required=True, help="Folder for episodes.jsonl and the reports.")
@click.option("--resume/--no-resume", default=True, show_default=True,
              help="Skip episodes already in the JSONL.")
@click.pass_context
@user_errors
def bench(ctx: click.Context, n_values: tuple[int, ...], scenes_dir: Path | None,
          seeds: int | None, seed_range: str | None, methods: tuple[str, ...], mode: str,
          budget: str, workers: int, cluster: str | None, out_dir: Path, resume: bool) -> None:
    """Run every method on the same seeded instances; append JSONL; write the reports."""
    from tamp.bench.report import write_reports
    from tamp.bench.runner import run_batch

    # One episode per scene file unless asked: a file is one instance, not a distribution.
    seed_values = _seeds(seeds, seed_range, default=1 if scenes_dir is not None else 10)
    jobs = _bench_jobs(ctx, n_values, seed_values, methods, mode, scenes_dir, budget)
    backend = None
    if cluster is not None:
        from tamp.bench.cluster import DaskBackend

        backend = DaskBackend(cluster, verbose=(ctx.obj or {}).get("verbose", False))
    out = out_dir / "episodes.jsonl"
    finished = _drain(run_batch(jobs, out, workers=workers, resume=resume, backend=backend))
    md, table = write_reports(out_dir)
    click.echo(f"{finished} new episodes ({len(jobs)} requested) in {out}; reports: {md}, "
               f"{table}")


def _drain(records: Any) -> int:
    """Count a batch's records; a cluster that fails is a one-line error."""
    from tamp.bench.cluster import ClusterError

    try:
        return sum(1 for _ in records)
    except ClusterError as exc:
        raise UserError(str(exc)) from None


@main.command()
@click.argument("out_dir", metavar="DIR", type=click.Path(file_okay=False, path_type=Path))
@user_errors
def report(out_dir: Path) -> None:
    """Regenerate DIR/summary.md and DIR/summary.csv from DIR/episodes.jsonl alone."""
    from tamp.bench.report import write_reports

    md, table = write_reports(out_dir)
    click.echo(f"wrote {md} and {table}")


if __name__ == "__main__":
    main()
