"""Top-down figure of a scene and a plan, beside the target's histogram (the paper's Fig. 6).

Left panel: the shelf seen from above (x to the robot's right, y into the shelf, the robot base
below the opening), the target in green and the obstacles in red, each relocated obstacle
numbered with its place in the relocation order, the dashed C-space disc of every obstacle
(radius r_o + r_t + r_s + r_g, the disc the target's centre line must miss), the edges of the
workspace cone and the target's approach corridor (half-width r_t + r_s + r_g).

Right panel: the normal histogram over the cone, as in the paper's Fig. 2(c) and Fig. 6: sectors
in degrees from -half-angle to +half-angle, 0 towards the robot base, minus the robot's left.
It is the histogram the plan recorded for the target when there is one; otherwise the exact
blocking intervals of the target (every object present) counted per 1 deg sector, an obstacle
counting in every sector its open interval overlaps (:func:`sector_counts`). Closed sectors
(the walls', or the plan histogram's ``closed_value``) are hatched grey, their bars capped so
the open sectors stay readable, and the exact free directions are shaded green.

matplotlib is imported inside :func:`draw_plan` and uses the ``Figure`` API without pyplot, so
it needs no display and leaves no global figure state behind.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tamp.core.hand import HandModel
from tamp.outputs import FIGURE_FORMATS, write_atomically
from tamp.scene import Scene
from tamp.task.geometry import (
    Layout,
    base_bearing,
    corridor_half_width,
    free_intervals,
    obstacle_intervals,
    preferred_direction,
    wall_window,
)
from tamp.task.hand import DISC
from tamp.task.plan import Decision, Plan
from tamp.task.pull import Pull
from tamp.task.push import Push
from tamp.task.slide import Slide
from tamp.task.sweep import min_blockers

if TYPE_CHECKING:
    from matplotlib.axes import Axes



def _output(path: str | Path) -> tuple[Path, str]:
    """``path`` and its format; ValueError for a suffix not in
    :data:`~tamp.outputs.FIGURE_FORMATS`."""
    path = Path(path)
    if path.suffix.lower() not in FIGURE_FORMATS:
        raise ValueError(f"cannot write {path.name!r}: the suffix must be one of "
                         f"{', '.join(FIGURE_FORMATS)}")
    fmt = path.suffix.lower()[1:]
    return path, fmt


def _two_panels() -> tuple[Any, tuple[Any, Any]]:
    """A figure with the top view on the left and the histogram on the right."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 5.4), layout="constrained")
    return fig, tuple(fig.subplots(1, 2, width_ratios=[1.0, 1.15]))
TARGET_COLOUR = "#2ca02c"
OBSTACLE_COLOUR = "#d62728"
WALL_COLOUR = "0.55"
PUSH_COLOUR = "#9467bd"
#: Pull arrows: drawn as the push arrows, in their own colour.
PULL_COLOUR = "#17becf"
CLOSED_COLOUR = "0.85"
BAR_COLOUR = "#4c72b0"
#: Closed sectors are drawn this much taller than the tallest open bar.
CLOSED_BAR_SCALE = 1.3
#: Object ids are written beside the discs only up to this many objects.
MAX_ID_LABELS = 40


@dataclass(frozen=True)
class _Direction:
    """The target direction to draw and how it was obtained."""

    theta: float  # approach frame (rad)
    label: str
    solid: bool
    slide: Slide | None = None


@dataclass(frozen=True)
class _Bars:
    centres_deg: np.ndarray
    widths_deg: np.ndarray
    heights: np.ndarray
    closed: np.ndarray
    ylabel: str
    source: str
    closed_label: str


def draw_plan(scene: Scene, plan: Plan | None, path: str | Path, *,
              title: str | None = None, hand: HandModel = DISC,
              pushes: Sequence[Push] = ()) -> Path:
    """Write the two-panel figure of ``scene`` (and ``plan``) to ``path``.

    Parameters
    ----------
    scene : Scene
        The scene at the start of the plan (every object present).
    plan : Plan or None
        A method's plan for ``scene``. Without one, the figure shows the target's exact
        blocking intervals and its least-blocked direction.
    path : str or Path
        Output file; the suffix picks the format (``.png``, ``.svg`` or ``.pdf``). Missing
        parent directories are created.
    title : str, optional
        Figure title; default names the scene, the method and the relocation count.
    hand : HandModel
        The hand whose blocking intervals are drawn (the plan's; default the paper's disc).
    pushes : sequence of Push
        Pushes to draw: each pushed object's move to its predicted end (the executor's choice
        where no order of grasps exists, :mod:`tamp.task.push_search`).

    Returns
    -------
    Path
        ``path``.
    """
    path, fmt = _output(path)
    fig, (ax_plan, ax_hist) = _two_panels()
    layout = Layout.from_scene(scene, hand)
    decision = _target_decision(plan)
    direction = _direction(layout, decision)
    _draw_topdown(ax_plan, scene, layout, plan, direction, pushes)
    _draw_histogram(ax_hist, scene, layout, decision, None if plan is None else plan.method,
                    direction)
    fig.suptitle(title if title is not None else _default_title(scene, plan))
    return write_atomically(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=120))


@dataclass(frozen=True)
class ExecutedStep:
    """One executed action, as :func:`draw_episode` draws it (an episode's step, read by name:
    :class:`tamp.executor.result.Step` has these fields).

    Attributes
    ----------
    kind : str
        ``pick`` or ``push``.
    object : str
        The object picked (for a push: the one the hand meets first).
    approach_deg : float
        World direction (deg) the object left along; for a push, the direction the hand left
        by (it pushed the opposite way).
    slide : Slide | None
        The pick's slide-and-pull, if it left by one.
    pushed : tuple of str
        A push's moved objects.
    push_distance : float | None
        How far the hand pushed (m).
    pulled : tuple of str
        A pull's moved objects.
    pull_distance : float | None
        How far the hand pulled (m).
    """

    kind: str
    object: str
    approach_deg: float
    slide: Slide | None = None
    pushed: tuple[str, ...] = ()
    push_distance: float | None = None
    pulled: tuple[str, ...] = ()
    pull_distance: float | None = None

    @classmethod
    def of(cls, step: Any) -> ExecutedStep:
        """The drawable part of an episode's step (any object with the fields above)."""
        return cls(kind=str(step.kind), object=str(step.object),
                   approach_deg=float(step.approach_deg), slide=step.slide,
                   pushed=tuple(step.pushed), push_distance=step.push_distance,
                   # steps recorded before pulls existed have no pull fields
                   pulled=tuple(getattr(step, "pulled", ())),
                   pull_distance=getattr(step, "pull_distance", None))


@dataclass(frozen=True)
class EpisodeMark:
    """What :func:`draw_episode` draws for one executed step.

    Attributes
    ----------
    number : int
        The step's place in the episode, from 1.
    kind : str
        ``pick``, ``slide`` (a pick by slide-and-pull) or ``push``.
    label : str
        The text beside the object: the step number, the object id and, for the last pick, that
        it is the target.
    anchor : tuple of float
        Where the label goes: the object's start (m).
    path : tuple of tuple of float
        The polyline drawn (m): a pick's way out to the front of the shelf (two legs for a
        slide), or a push's move of the object the hand met.
    target : bool
        The step picks the target.
    """

    number: int
    kind: str
    label: str
    anchor: tuple[float, float]
    path: tuple[tuple[float, float], ...]
    target: bool = False


def episode_marks(scene: Scene, steps: Sequence[ExecutedStep]) -> tuple[EpisodeMark, ...]:
    """The marks of an episode's executed steps, in order, drawn from where each object stood
    at the start (the episode records where obstacles were put down, not where pushes left
    their neighbours)."""
    span = max(scene.shelf.width, scene.shelf.depth)
    marks = []
    for k, step in enumerate(steps, start=1):
        o = scene.object(step.object)
        start = (o.x, o.y)
        if step.kind in ("push", "pull"):
            pull = step.kind == "pull"
            # the hand pushes opposite its exit; a pull moves the objects along it
            phi = math.radians(step.approach_deg + (0.0 if pull else 180.0))
            length = (step.pull_distance if pull else step.push_distance) or 0.0
            end = (o.x + length * math.cos(phi), o.y + length * math.sin(phi))
            moved = ", ".join(step.pulled if pull else step.pushed) or step.object
            marks.append(EpisodeMark(k, str(step.kind), f"{k}: {step.kind} {moved} "
                                     f"{length * 1000:.0f} mm", start, (start, end)))
            continue
        phi = math.radians(step.approach_deg)
        target = step.object == scene.target
        role = " (target)" if target else ""
        if step.slide is None:
            marks.append(EpisodeMark(k, "pick", f"{k}: {step.object}{role}", start,
                                     (start, _to_front(start, phi, span)), target))
        else:
            turn = step.slide.turning_point(o.x, o.y, phi)
            marks.append(EpisodeMark(k, "slide", f"{k}: {step.object}{role}, slide", start,
                                     (start, turn, _to_front(turn, step.slide.exit_phi, span)),
                                     target))
    return tuple(marks)


def draw_episode(scene: Scene, steps: Sequence[ExecutedStep], path: str | Path, *,
                 title: str | None = None, hand: HandModel = DISC) -> Path:
    """Write the top-down figure of an executed episode: every object by its id, and each
    executed step in order (the picks' ways out, slides as their two legs, the pushes), beside
    the target's exact blocking histogram at the start.

    Parameters
    ----------
    scene : Scene
        The scene at the start of the episode.
    steps : sequence of ExecutedStep
        The executed steps, in order (:meth:`ExecutedStep.of` of an episode's steps).
    path : str or Path
        Output file (``.png``, ``.svg`` or ``.pdf``).
    title : str, optional
    hand : HandModel
        The hand the episode planned for (its blocking intervals are drawn).

    Returns
    -------
    Path
        ``path``.
    """
    from matplotlib.lines import Line2D

    path, fmt = _output(path)
    fig, (ax_plan, ax_hist) = _two_panels()
    layout = Layout.from_scene(scene, hand)
    _draw_topdown(ax_plan, scene, layout, None, None, ids=True)
    colours = {"pick": OBSTACLE_COLOUR, "slide": OBSTACLE_COLOUR, "push": PUSH_COLOUR,
               "pull": PULL_COLOUR}
    for mark in episode_marks(scene, steps):
        colour = TARGET_COLOUR if mark.target else colours[mark.kind]
        xs, ys = zip(*mark.path, strict=True)
        ax_plan.plot(xs[:-1], ys[:-1], color=colour, linewidth=1.4, zorder=6)
        ax_plan.annotate("", xy=mark.path[-1], xytext=mark.path[-2], zorder=6,
                         arrowprops={"arrowstyle": "-|>", "color": colour,
                                     "linewidth": 2.2 if mark.kind in ("push", "pull")
                                     else 1.4})
        ax_plan.annotate(mark.label, mark.anchor, textcoords="offset points",
                         xytext=(6, 6 + 7 * (mark.number % 2)), fontsize=7, color=colour,
                         fontweight="bold", zorder=7)
    ax_plan.set_title("top view: the executed steps, in order", fontsize=10)
    handles = list(ax_plan.get_legend().legend_handles) if ax_plan.get_legend() else []
    handles += [Line2D([], [], color=OBSTACLE_COLOUR, linewidth=1.4, label="relocation"),
                Line2D([], [], color=PUSH_COLOUR, linewidth=2.2, label="push"),
                Line2D([], [], color=PULL_COLOUR, linewidth=2.2, label="pull"),
                Line2D([], [], color=TARGET_COLOUR, linewidth=1.4, label="target out")]
    ax_plan.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7,
                   frameon=False)
    _draw_histogram(ax_hist, scene, layout, None, None, None)
    fig.suptitle(title if title is not None else f"{scene.name}: the episode, "
                 f"{len(steps)} step{'s' if len(steps) != 1 else ''}")
    return write_atomically(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=120))


# --------------------------------------------------------------- choices
def _target_decision(plan: Plan | None) -> Decision | None:
    if plan is None:
        return None
    for d in plan.decisions:
        if d.object == plan.target:
            return d
    return None


def _direction(layout: Layout, decision: Decision | None) -> _Direction | None:
    """The plan's direction for the target, or the best one the exact geometry offers."""
    if decision is not None:
        label = "approach (plan)" if decision.slide is None else "slide-and-pull (plan)"
        return _Direction(math.radians(decision.theta_deg), label, solid=True,
                          slide=decision.slide)
    i, present = layout.target, layout.all_present()
    free = free_intervals(layout, i, present)
    if free.shape[0]:
        return _Direction(preferred_direction(free), "free approach (exact)", solid=True)
    sweep = min_blockers(layout, i, present)
    if sweep.trapped:
        return None
    return _Direction(sweep.theta, f"fewest blockers ({sweep.count})", solid=False)


def _default_title(scene: Scene, plan: Plan | None) -> str:
    if plan is None:
        return f"{scene.name}: target {scene.target}"
    if not plan.feasible:
        return f"{scene.name}: {plan.method} - infeasible ({plan.reason})"
    count = len(plan.relocations or ())
    return f"{scene.name}: {plan.method} - {count} relocation{'s' if count != 1 else ''}"


# -------------------------------------------------------------- top-down
def _draw_topdown(ax: Axes, scene: Scene, layout: Layout, plan: Plan | None,
                  direction: _Direction | None, pushes: Sequence[Push] = (), *,
                  ids: bool = False) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch, Polygon, Rectangle

    shelf = scene.shelf
    width, depth, t = shelf.width, shelf.depth, shelf.wall_thickness
    for x, y, w, h in ((-t, 0.0, t, depth + t), (width, 0.0, t, depth + t),
                       (-t, depth, width + 2 * t, t)):
        ax.add_patch(Rectangle((x, y), w, h, facecolor=WALL_COLOUR, edgecolor="none"))
    ax.plot([0.0, width], [0.0, 0.0], color=WALL_COLOUR, linestyle=":", linewidth=1.0)
    bx, by = scene.robot.base
    ax.plot([bx], [by], marker="s", markersize=10, color="black")
    ax.annotate("robot base", (bx, by), textcoords="offset points", xytext=(8, -4), fontsize=8)

    target = scene.object(scene.target)
    tx, ty = target.x, target.y
    reach = corridor_half_width(layout, layout.target)  # r_t + r_s + r_g, or the hand's strip
    phi0 = base_bearing(layout, layout.target)
    span = max(width, depth)

    half = layout.half_angle
    for edge in (-half, half):
        ex, ey = _to_front((tx, ty), phi0 + edge, span)
        ax.plot([tx, ex], [ty, ey], color="0.35", linestyle="-.", linewidth=0.9)

    if direction is not None:
        phi = phi0 + direction.theta
        legs = [((tx, ty), phi, _to_front((tx, ty), phi, span))]
        if direction.slide is not None:
            turn = direction.slide.turning_point(tx, ty, phi)
            exit_phi = direction.slide.exit_phi
            legs = [((tx, ty), phi, turn), (turn, exit_phi, _to_front(turn, exit_phi, span))]
        for (sx, sy), leg_phi, (ex, ey) in legs:
            ux, uy = math.cos(leg_phi), math.sin(leg_phi)
            nx, ny = -uy * reach, ux * reach
            ax.add_patch(Polygon([(sx + nx, sy + ny), (ex + nx, ey + ny), (ex - nx, ey - ny),
                                  (sx - nx, sy - ny)], closed=True, facecolor=TARGET_COLOUR,
                                 alpha=0.12 if direction.solid else 0.06, edgecolor="none"))
            ax.annotate("", xy=(ex, ey), xytext=(sx, sy),
                        arrowprops={"arrowstyle": "-|>", "color": TARGET_COLOUR,
                                    "linewidth": 1.8,
                                    "linestyle": "-" if direction.solid else "--"})
    # the relocated objects' slide-and-pulls: their two legs, thin
    for d in () if plan is None else plan.decisions:
        if d.slide is None or d.object == scene.target:
            continue
        o = scene.object(d.object)
        phi = math.radians(d.approach_deg)
        turn = d.slide.turning_point(o.x, o.y, phi)
        front = _to_front(turn, d.slide.exit_phi, span)
        ax.plot([o.x, turn[0], front[0]], [o.y, turn[1], front[1]], color=OBSTACLE_COLOUR,
                linewidth=1.0, linestyle="-", alpha=0.8, zorder=2)

    # pushes and pulls: every moved object's move to its predicted end
    for push in pushes:
        colour = _move_colour(push)
        for name, x, y in push.moved:
            o = scene.object(name)
            ax.annotate("", xy=(x, y), xytext=(o.x, o.y), zorder=6,
                        arrowprops={"arrowstyle": "-|>", "color": colour, "linewidth": 2.2})
            ax.add_patch(Circle((x, y), o.radius, fill=False, edgecolor=colour,
                                linestyle="--", linewidth=1.2, zorder=6))

    order = _relocation_order(plan)
    label_ids = ids or len(scene.objects) <= MAX_ID_LABELS
    for o in scene.objects:
        is_target = o.id == scene.target
        colour = TARGET_COLOUR if is_target else OBSTACLE_COLOUR
        if o.shape == "box" and o.half_extents is not None:
            # The true footprint, inside the circumscribed disc the task layer plans with.
            ax.add_patch(Polygon(_box_corners(o.x, o.y, o.half_extents, o.yaw_deg),
                                 closed=True, facecolor=colour, edgecolor="black",
                                 linewidth=0.6, alpha=0.9, zorder=3))
            ax.add_patch(Circle((o.x, o.y), o.radius, fill=False, edgecolor="black",
                                linestyle=":", linewidth=0.6, zorder=3))
        else:
            ax.add_patch(Circle((o.x, o.y), o.radius, facecolor=colour, edgecolor="black",
                                linewidth=1.4 if is_target else 0.6, alpha=0.9,
                                zorder=5 if is_target else 3))
        if not is_target:
            ax.add_patch(Circle((o.x, o.y), o.radius + reach, fill=False, edgecolor=colour,
                                linestyle="--", linewidth=0.7, alpha=0.55, zorder=2))
        if o.id in order:
            ax.text(o.x, o.y, str(order[o.id]), ha="center", va="center", fontsize=10,
                    fontweight="bold", color="white", zorder=4)
        elif label_ids:
            ax.text(o.x, o.y, o.id, ha="center", va="center", fontsize=6.5, zorder=4,
                    color="white" if is_target else "black")

    ax.set_xlim(-t - 0.05, width + t + 0.05)
    ax.set_ylim(min(by, 0.0) - 0.06, depth + t + 0.04)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), to the robot's right")
    ax.set_ylabel("y (m), into the shelf")
    ax.set_title("top view (numbers: relocation order)", fontsize=10)
    handles = [
        Patch(facecolor=TARGET_COLOUR, label=f"target {scene.target}"),
        Patch(facecolor=OBSTACLE_COLOUR, label="obstacle"),
        Line2D([], [], color=OBSTACLE_COLOUR, linestyle="--", linewidth=0.8,
               label="C-space disc" if layout.hand.is_disc else "C-space disc (hand, far)"),
        Line2D([], [], color="0.35", linestyle="-.", linewidth=0.9, label="cone edge"),
    ]
    if direction is not None:
        handles.append(Line2D([], [], color=TARGET_COLOUR, linewidth=1.8,
                              linestyle="-" if direction.solid else "--", label=direction.label))
    for kind in dict.fromkeys(_move_kind(push) for push in pushes):
        handles.append(Line2D([], [], color=PULL_COLOUR if kind == "pull" else PUSH_COLOUR,
                              linewidth=2.2, label=f"{kind} (predicted end dashed)"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7,
              frameon=False)


def _move_kind(move: Push) -> str:
    return "pull" if isinstance(move, Pull) else "push"


def _move_colour(move: Push) -> str:
    return PULL_COLOUR if isinstance(move, Pull) else PUSH_COLOUR


def _box_corners(x: float, y: float, half_extents: tuple[float, float, float],
                 yaw_deg: float) -> np.ndarray:
    """World corners (m) of a box footprint centred at (x, y), turned by yaw (deg)."""
    hx, hy = half_extents[0], half_extents[1]
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    box_corners = np.array([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)])
    world_from_box = np.array([[c, -s], [s, c]])
    return box_corners @ world_from_box.T + (x, y)


def _to_front(start: tuple[float, float], phi: float, span: float) -> tuple[float, float]:
    """Where the ray from ``start`` along world direction phi (rad) crosses y = 0, a little
    beyond; rays that never reach it are cut at ``span`` (m)."""
    x0, y0 = start
    ux, uy = math.cos(phi), math.sin(phi)
    length = y0 / -uy + 0.04 if uy < -1e-9 else span
    length = min(length, 3.0 * span)
    return x0 + length * ux, y0 + length * uy


def _relocation_order(plan: Plan | None) -> dict[str, int]:
    if plan is None:
        return {}
    moved = [d.object for d in plan.decisions if d.object != plan.target]
    return {object_id: k for k, object_id in enumerate(moved, start=1)}


# -------------------------------------------------------------- histogram
@dataclass(frozen=True)
class SectorCounts:
    """The target's exact blocking intervals, counted per sector of the cone.

    Attributes
    ----------
    edges_deg : ndarray, shape (S + 1,)
        Sector edges in the target's approach frame (deg), from -half-angle to +half-angle.
    counts : ndarray of int, shape (S,)
        Obstacles whose open blocking interval overlaps each sector: a sector counts as free
        only if no obstacle blocks any part of it.
    closed : ndarray of bool, shape (S,)
        Sectors whose centre the side walls close.
    """

    edges_deg: np.ndarray
    counts: np.ndarray
    closed: np.ndarray

    @property
    def centres_deg(self) -> np.ndarray:
        return 0.5 * (self.edges_deg[:-1] + self.edges_deg[1:])


def sector_counts(scene: Scene, sector_deg: float = 1.0, hand: HandModel = DISC
                  ) -> SectorCounts:
    """Count the target's blocking obstacles per sector, every object present.

    Parameters
    ----------
    scene : Scene
    sector_deg : float
        Nominal sector width (deg); the cone is cut into ``ceil(2 * half / sector_deg)`` equal
        sectors.
    hand : HandModel
        The hand whose blocking intervals are counted.
    """
    layout = Layout.from_scene(scene, hand)
    half = math.degrees(layout.half_angle)  # the robot's hand plans in the arm's wider cone
    edges = np.linspace(-half, half, math.ceil(2.0 * half / sector_deg) + 1)
    lo, hi = edges[:-1], edges[1:]
    _, beta, gamma, _ = obstacle_intervals(layout, layout.target, layout.all_present())
    starts, ends = np.degrees(beta - gamma), np.degrees(beta + gamma)
    counts = np.sum((starts[None, :] < hi[:, None]) & (ends[None, :] > lo[:, None]), axis=1)
    wall_lo, wall_hi = np.degrees(wall_window(layout, layout.target))
    centres = 0.5 * (lo + hi)
    return SectorCounts(edges, counts, (centres < wall_lo) | (centres > wall_hi))


def _bars(scene: Scene, decision: Decision | None, method: str | None, hand: HandModel
          ) -> _Bars:
    if decision is not None and decision.histogram is not None:
        h = decision.histogram
        centres = np.asarray(h.sectors_deg, dtype=float)
        heights = np.asarray(h.magnitude, dtype=float)
        spacing = float(np.median(np.diff(centres))) if centres.size > 1 else 1.0
        return _Bars(centres, np.full(centres.size, spacing), heights,
                     heights >= h.closed_value,
                     "obstacle density" if method == "gaussian" else "vector magnitude",
                     f"{method}'s histogram",
                     "closed, capped")
    counts = sector_counts(scene, hand=hand)
    return _Bars(counts.centres_deg, np.diff(counts.edges_deg), counts.counts.astype(float),
                 counts.closed, "blocking obstacles per sector", "exact blocking intervals",
                 "closed (walls), capped")


def _draw_histogram(ax: Axes, scene: Scene, layout: Layout, decision: Decision | None,
                    method: str | None, direction: _Direction | None) -> None:
    bars = _bars(scene, decision, method, layout.hand)
    open_heights = bars.heights[~bars.closed]
    tallest = float(open_heights.max()) if open_heights.size else 0.0
    cap = CLOSED_BAR_SCALE * (tallest if tallest > 0.0 else 1.0)
    is_open = ~bars.closed
    ax.bar(bars.centres_deg[is_open], bars.heights[is_open], width=bars.widths_deg[is_open],
           color=BAR_COLOUR, edgecolor="none", label="obstacles")
    if bars.closed.any():
        ax.bar(bars.centres_deg[bars.closed], np.full(int(bars.closed.sum()), cap),
               width=bars.widths_deg[bars.closed], color=CLOSED_COLOUR, edgecolor="0.5",
               linewidth=0.3, hatch="//", label=bars.closed_label)
    free = np.degrees(free_intervals(layout, layout.target, layout.all_present()))
    for k, (a, b) in enumerate(free.tolist()):
        ax.axvspan(a, b, color=TARGET_COLOUR, alpha=0.18, linewidth=0,
                   label="free (exact)" if k == 0 else None)
    if direction is not None:
        ax.axvline(math.degrees(direction.theta), color=TARGET_COLOUR,
                   linestyle="-" if direction.solid else "--", linewidth=1.5,
                   label=direction.label)
    half = math.degrees(layout.half_angle)
    ax.set_xlim(-half, half)
    ax.set_ylim(0.0, cap * 1.08)
    ax.set_xlabel("direction from the target (deg): 0 = to the base, - = robot's left")
    ax.set_ylabel(bars.ylabel)
    ax.set_title(f"histogram of {scene.target} ({bars.source})", fontsize=10)
    ax.legend(loc="upper right", fontsize=7)
